"""The learners of the comparison: how each trains, at what budget, on how many seeds.

Every learner trains through its own command line (``pursuit evolve``, ``pursuit baseline
train``, ``examples/rllib_ppo.py``) in a child process (:mod:`pursuit.learners.child`), so a
learner added to those commands joins the comparison by name: ``marl:ALGO`` is any algorithm
``pursuit baseline train`` accepts (``marl:vdn`` once the MARL registry has it).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_GA_TINY = ("--generations", "4", "--restarts", "1", "--final-episodes", "2", "--eval-episodes", "4",
            "--episodes-per-generation", "2", "--curriculum", "none", "--checkpoint-every", "2",
            "--snapshot-every", "2")
_MARL_TINY = ("--timesteps", "3200", "--n-worlds", "4", "--set", "minibatch_frames=40",
              "--set", "eval_every=1", "--set", "eval_episodes=8", "--set", "final_episodes=16",
              "--set", "hidden=[16]", "--set", "critic_hidden=[16]", "--set", "updates_per_iteration=2",
              "--set", "batch_frames=16")
_PPO_TINY = ("--timesteps", "1600", "--n-worlds", "2", "--set", "n_steps=20", "--set", "batch_size=200",
             "--set", "warm_start_episodes=8", "--eval-every", "800", "--eval-episodes", "8")
KINDS = ("scripted", "evolve", "sb3", "rllib", "marl")


@dataclass(frozen=True)
class Learner:
    """One learner of the comparison (a row group of the tables).

    Attributes:
        name: the ``--learners`` name and the run folders' prefix.
        label: the tables' name of the learner.
        kind: ``"scripted"`` (a fixed team, nothing trained: one row), ``"evolve"``,
            ``"sb3"``, ``"rllib"`` or ``"marl"`` (how it trains, resumes and logs its curve).
        args: the training command's own flags at the default budget (scripted: the team spec).
        tiny: the flags that replace ``args`` under ``--tiny``.
        seeds: training seeds at the default (``0 .. seeds-1``).
    """

    name: str
    label: str
    kind: str
    args: tuple[str, ...] = ()
    tiny: tuple[str, ...] = ()
    seeds: int = 5

    @property
    def trained(self) -> bool:
        """Whether the learner trains (else it is a scripted team, evaluated once)."""
        return self.kind != "scripted"


def _marl(algo: str, label: str, seeds: int = 5) -> Learner:
    name = algo if algo in ("mappo", "ippo", "qmix") else f"marl_{algo}"
    return Learner(name, label, "marl", (algo,), (algo, *_MARL_TINY), seeds)


LEARNERS: tuple[Learner, ...] = (
    Learner("random", "random", "scripted", ("random",), seeds=1),
    Learner("greedy", "greedy", "scripted", ("greedy",), seeds=1),
    Learner("distributed", "distributed", "scripted", ("distributed",), seeds=1),
    Learner("distributed_nearest", "distributed (nearest first)", "scripted",
            ("distributed:nearest",), seeds=1),
    # 6,000 generations; 24 snapshots make the learning curve
    Learner("ga", "GA default", "evolve", ("--snapshot-every", "250"), _GA_TINY, seeds=10),
    # cmaes scales its generations to the default's episode budget: 600
    Learner("cmaes", "GA cmaes", "evolve", ("--method", "cmaes", "--snapshot-every", "25"),
            ("--method", "cmaes", "--population", "20", *_GA_TINY)),
    Learner("map_elites", "GA map-elites", "evolve",
            ("--method", "map-elites", "--snapshot-every", "250"), ("--method", "map-elites", *_GA_TINY)),
    # 4,000,000 agent-steps; a rollout is 25,600
    Learner("ppo", "SB3 PPO (greedy warm start)", "sb3", ("ppo", "--eval-every", "204800"),
            ("ppo", *_PPO_TINY)),
    Learner("ppo_scratch", "SB3 PPO from scratch", "sb3",
            ("ppo", "--warm-start", "none", "--eval-every", "204800"),
            ("ppo", "--warm-start", "none", *_PPO_TINY)),
    # 1,000,000 agent-steps
    Learner("dqn", "SB3 DQN", "sb3", ("dqn", "--eval-every", "50000"),
            ("dqn", "--timesteps", "800", "--n-worlds", "1", "--set", "learning_starts=100",
             "--set", "buffer_size=1000", "--set", "batch_size=32", "--eval-every", "400",
             "--eval-episodes", "8")),
    # 1,000,000 agent-steps, sampled by 2 env runners (Ray actors); a sampling round may
    # wait 10 minutes when other processes share the cores
    Learner("rllib_ppo", "RLlib PPO", "rllib", ("--timesteps", "1000000", "--sample-timeout", "600"),
            ("--timesteps", "800", "--env-runners", "0", "--set", "train_batch_size=100",
             "--set", "minibatch_size=100"), seeds=3),
    _marl("mappo", "MAPPO", seeds=10),
    _marl("ippo", "IPPO", seeds=10),
    _marl("qmix", "QMIX"),
)
BY_NAME = {learner.name: learner for learner in LEARNERS}


def learner(name: str) -> Learner:
    """The learner called ``name``: one of :data:`BY_NAME` or ``marl:ALGO``."""
    if name in BY_NAME:
        return BY_NAME[name]
    if name.startswith("marl:") and name[5:].isidentifier():
        algo = name[5:].lower()
        return BY_NAME.get(algo) or _marl(algo, algo.upper())
    raise ValueError(f"--learners: unknown learner {name!r}; allowed: {', '.join(BY_NAME)}, "
                     f"or marl:ALGO (an algorithm of pursuit baseline train)")


#: Files that mark a finished run folder of each kind.
FINISHED = {"evolve": ("summary.json", "team.npz"), "sb3": ("model.json", "model.zip"),
            "rllib": ("rllib.json",), "marl": ("summary.json", "model.json", "model.npz")}


def finished(who: Learner, folder: Path) -> bool:
    """Whether ``folder`` holds the learner's finished model (then it is not trained again)."""
    return who.trained and all((folder / f).is_file() for f in FINISHED[who.kind])


def _pick(flags: tuple[str, ...], *names: str) -> list[str]:
    """The ``--name value`` pairs of ``flags`` named in ``names``."""
    return [x for k, f in enumerate(flags[:-1]) if f in names for x in (f, flags[k + 1])]


def train_command(who: Learner, seed: int, folder: Path, tiny: bool) -> list[str]:
    """The command that trains (or resumes) ``who`` with ``seed`` into ``folder``."""
    child = [sys.executable, "-m", "pursuit.learners.child"]
    flags = who.tiny if tiny else who.args
    if who.kind == "evolve":
        if (folder / "checkpoint.npz").is_file():  # interrupted: resume with its saved settings
            return [*child, "pursuit", "evolve", "--resume", str(folder), "--no-progress",
                    "--no-gif", *_pick(flags, "--snapshot-every", "--eval-episodes")]
        return [*child, "pursuit", "evolve", *flags, "--seed", str(seed), "--out", str(folder),
                "--no-progress", "--no-gif"]
    if who.kind == "sb3":
        return [*child, "pursuit", "baseline", "train", *flags, "--seed", str(seed), "--out",
                str(folder), "--no-progress", "--force"]
    if who.kind == "marl":
        again = ["--resume", "--force"] if (folder / "checkpoint.pt").is_file() else ["--force"]
        return [*child, "pursuit", "baseline", "train", *flags, "--seed", str(seed), "--out",
                str(folder), "--no-progress", *again]
    if who.kind == "rllib":
        return [*child, "script", str(ROOT / "examples" / "rllib_ppo.py"), *flags, "--seed",
                str(seed), "--out", str(folder)]
    raise ValueError(f"learner {who.name} has no training command")
