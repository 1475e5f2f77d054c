"""Cooperative multi-agent RL for the pursuit game: MAPPO, IPPO and QMIX through BenchMARL.

The algorithms are BenchMARL's (on TorchRL); this module is the training program
around them, read top to bottom:

1. :class:`MarlConfig` -- every argument in one dataclass (the CLI's flags).
2. :func:`make_experiment` -- a BenchMARL ``Experiment`` on the pursuit task
   (:mod:`baselines.marl_task`) over the native batched env
   (:mod:`baselines.torchrl_env`): B worlds stepped per call, one policy shared
   by the 20 predators; MAPPO's and QMIX's centralised parts read the global state.
3. :func:`train` -- the loop: per iteration, collect one episode of every world
   (``n_worlds x max_cycles`` env steps), train on it (BenchMARL's losses and
   optimisers), switch the curriculum stage at its boundary, evaluate the shared
   policy on held-out episodes of the run's own game every ``eval_every``
   iterations, checkpoint atomically every ``checkpoint_seconds`` and on
   SIGINT / SIGTERM. ``resume=True`` continues from the checkpoint with the
   same result as an uninterrupted run.
4. The model: ``model.npz`` (weights only) and ``model.json`` (the sidecar), played
   without torch by :class:`baselines.marl_policy.MarlTeam`; plus ``metrics.csv``,
   ``reward.png`` and ``summary.json``.

The curriculum is the one the GA's study found: the random-tie prey and a bonus per
encircled step first, then the paper's game (``curriculum="encircle"``, see
:mod:`baselines.curriculum`). Needs the ``marl`` extra.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pursuit_env  # noqa: F401 - sets OpenMP's passive wait before torch loads its runtime
from baselines.curriculum import Stage, parse_curriculum, stage_steps
from baselines.marl_policy import ALGOS, MarlTeam, save_policy
from pursuit_common.atomic import atomic_savefig, atomic_write_csv, atomic_write_text
from pursuit_common.signals import RunInterrupted, StopSignals
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED, run_episodes, summarize

#: Held-out evaluation of the trainers: ``pursuit eval``'s seed (the toolkit's one protocol);
#: training worlds are drawn from the run's own seed.
EVAL_SEED = HELD_OUT_SEED
CHECKPOINT = "checkpoint.pt"
ON_POLICY = ("mappo", "ippo")


@dataclass
class MarlConfig:
    """Every setting of a MARL training run (one field per CLI flag).

    Attributes:
        algo: ``"mappo"`` (PPO, centralised critic on the global state), ``"ippo"``
            (PPO, each predator's critic on its own observation) or ``"qmix"``
            (value decomposition: per-predator Q-networks and a monotonic mixer on
            the global state).
        agent_steps: training budget in agent-steps (env steps x predators); ``0``: the
            algorithm's default (:data:`DEFAULT_AGENT_STEPS`).
        n_worlds: worlds stepped per call; one iteration collects one episode of each.
        seed: seeds the training worlds and the networks.
        reward: ``"team"`` (every predator gets the world's mean reward) or ``"own"``.
        curriculum: a named curriculum (``baselines.curriculum.CURRICULA``) or a list
            of stages; its last stage should be the run's own game.
        lr, gamma: Adam's learning rate; the discount.
        lmbda, clip_epsilon, entropy_coef, epochs, minibatch_frames: PPO's GAE lambda,
            ratio clip, entropy bonus, passes over each iteration's data and minibatch
            size in env steps (MAPPO / IPPO).
        buffer_frames, batch_frames, updates_per_iteration, eps_start, eps_end:
            QMIX's replay memory (env steps), sample size, gradient steps per
            iteration and epsilon-greedy schedule (annealed over the first third).
        hidden, critic_hidden: hidden layer widths of the shared policy and the critic.
        act: how the saved team acts: ``"sample"`` (softmax draw) or ``"argmax"``;
            ``None``: sample for PPO, argmax for QMIX.
        eval_every, eval_episodes: held-out evaluation every so many iterations, on
            so many episodes of the run's own game.
        final_episodes: episodes of the final held-out evaluation (``summary.json``).
        checkpoint_seconds: wall time between checkpoints.
        threads: torch threads (numba's kernels run on one: their OpenMP pools
            contend with torch's).
    """

    algo: str = "mappo"
    agent_steps: int = 0
    n_worlds: int = 100
    seed: int = 0
    reward: str = "team"
    curriculum: Any = "encircle"
    lr: float = 1e-3
    gamma: float = 0.99
    lmbda: float = 0.9
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    epochs: int = 4
    minibatch_frames: int = 500
    buffer_frames: int = 200_000
    batch_frames: int = 256
    updates_per_iteration: int = 50
    eps_start: float = 0.8
    eps_end: float = 0.05
    hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (128, 128)
    act: str | None = None
    eval_every: int = 25
    eval_episodes: int = 200
    final_episodes: int = HELD_OUT_EPISODES
    checkpoint_seconds: float = 60.0
    threads: int = 1
    game: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_marl_config(self)

    @property
    def action_rule(self) -> str:
        """How the saved team acts (``act`` or the algorithm's default)."""
        return self.act or ("argmax" if self.algo == "qmix" else "sample")

    def budget(self) -> int:
        """The agent-step budget (``agent_steps`` or the algorithm's default)."""
        return self.agent_steps or DEFAULT_AGENT_STEPS[self.algo]

    def game_config(self) -> PursuitConfig:
        """The run's own game (the default game with ``game`` applied)."""
        return PursuitConfig().replace(self.game)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (``config.json``, the checkpoint, the sidecar)."""
        d = dataclasses.asdict(self)
        d["hidden"], d["critic_hidden"] = list(self.hidden), list(self.critic_hidden)
        d["curriculum"] = [s.to_dict() for s in self.stages()]
        return d

    def stages(self) -> tuple[Stage, ...]:
        """The curriculum's stages."""
        return parse_curriculum(self.curriculum)


#: Default budgets (agent-steps) of ``pursuit baseline train mappo|ippo|qmix``.
DEFAULT_AGENT_STEPS = {"mappo": 20_000_000, "ippo": 20_000_000, "qmix": 10_000_000}


def _number(cfg: MarlConfig, name: str, lo: float, hi: float, integer: bool = False) -> None:
    v = getattr(cfg, name)
    ok = not isinstance(v, bool) and isinstance(v, int if integer else int | float)
    if not ok or not math.isfinite(v) or not lo <= v <= hi:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name} must be {kind} in [{lo:g}, {hi:g}], got {v!r}")


def check_marl_config(cfg: MarlConfig) -> None:
    """Validate every field; raises ``ValueError`` naming the field and what is allowed."""
    if cfg.algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {cfg.algo!r}")
    if cfg.reward not in ("team", "own"):
        raise ValueError(f"reward must be 'team' or 'own', got {cfg.reward!r}")
    if cfg.act is not None and cfg.act not in ("sample", "argmax"):
        raise ValueError(f"act must be 'sample', 'argmax' or None, got {cfg.act!r}")
    for name, lo, hi in (("agent_steps", 0, 10**11), ("n_worlds", 1, 100_000), ("seed", 0, 2**32 - 1),
                         ("epochs", 1, 100), ("minibatch_frames", 1, 10**7),
                         ("buffer_frames", 1, 10**8), ("batch_frames", 1, 10**6),
                         ("updates_per_iteration", 1, 10**5), ("eval_every", 1, 10**6),
                         ("eval_episodes", 1, 10**6), ("final_episodes", 1, 10**7),
                         ("threads", 1, 256)):
        _number(cfg, name, lo, hi, integer=True)
    for name, lo, hi in (("lr", 1e-8, 1.0), ("gamma", 0.0, 1.0), ("lmbda", 0.0, 1.0),
                         ("clip_epsilon", 1e-4, 10.0), ("entropy_coef", 0.0, 10.0),
                         ("eps_start", 0.0, 1.0), ("eps_end", 0.0, 1.0),
                         ("checkpoint_seconds", 0.0, 1e7)):
        _number(cfg, name, lo, hi)
    for name in ("hidden", "critic_hidden"):
        v = getattr(cfg, name)
        if (not isinstance(v, list | tuple) or not 1 <= len(v) <= 8
                or any(isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= 4096 for x in v)):
            raise ValueError(f"{name} must be 1..8 layer widths in 1..4096, got {v!r}")
        setattr(cfg, name, tuple(v))
    if not isinstance(cfg.game, dict):
        raise ValueError(f"game must be a dict of game options, got {cfg.game!r}")
    game = cfg.game_config()
    for k, s in enumerate(cfg.stages()):
        stage_game = s.config(game)
        for attr in ("shape", "n_predators", "n_prey", "obs_dim"):
            if getattr(stage_game, attr) != getattr(game, attr):
                raise ValueError(f"curriculum stage {k} changes {attr}; a stage may change the "
                                 "rules, not the shapes of the game")


# -- the experiment ------------------------------------------------------------
def make_experiment(cfg: MarlConfig, stage: Stage, folder: str) -> Any:
    """A BenchMARL experiment of ``cfg`` whose env plays ``stage`` (logs to ``folder``)."""
    import torch.nn as nn
    from benchmarl.algorithms import IppoConfig, MappoConfig, QmixConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from baselines.marl_task import PursuitTask

    game = stage.config(cfg.game_config())
    task = PursuitTask.PURSUIT.get_task({
        "game": game.to_dict(), "reward": stage.reward or cfg.reward,
        "capture_bonus": float(stage.capture_bonus or 0.0)})
    ec = ExperimentConfig.get_from_yaml()
    frames = cfg.n_worlds * game.max_cycles  # one episode of every world per iteration
    ec.on_policy_collected_frames_per_batch = ec.off_policy_collected_frames_per_batch = frames
    ec.on_policy_n_envs_per_worker = ec.off_policy_n_envs_per_worker = cfg.n_worlds
    ec.max_n_frames = frames * n_iterations(cfg)
    ec.on_policy_n_minibatch_iters = cfg.epochs
    ec.on_policy_minibatch_size = min(cfg.minibatch_frames, frames)
    ec.off_policy_memory_size = cfg.buffer_frames
    ec.off_policy_train_batch_size = cfg.batch_frames
    ec.off_policy_n_optimizer_steps = cfg.updates_per_iteration
    ec.exploration_eps_init, ec.exploration_eps_end = cfg.eps_start, cfg.eps_end
    ec.exploration_anneal_frames = max(1, ec.max_n_frames // 3)
    ec.lr, ec.gamma = cfg.lr, cfg.gamma
    ec.evaluation, ec.render, ec.loggers, ec.create_json = False, False, [], False
    ec.checkpoint_interval, ec.checkpoint_at_end = 0, False
    ec.exclude_buffer_from_checkpoint = False  # its sampler state keeps a resume identical
    ec.save_folder = folder
    if cfg.algo in ON_POLICY:
        ac = (MappoConfig if cfg.algo == "mappo" else IppoConfig).get_from_yaml()
        ac.entropy_coef, ac.clip_epsilon, ac.lmbda = cfg.entropy_coef, cfg.clip_epsilon, cfg.lmbda
    else:
        ac = QmixConfig.get_from_yaml()
    model = MlpConfig(num_cells=list(cfg.hidden), activation_class=nn.Tanh, layer_class=nn.Linear)
    critic = MlpConfig(num_cells=list(cfg.critic_hidden), activation_class=nn.Tanh,
                       layer_class=nn.Linear)
    import logging
    import warnings

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines on buffer creation
    with warnings.catch_warnings():
        # TorchRL 0.11 renames SyncDataCollector, which BenchMARL 1.5 still builds.
        warnings.filterwarnings("ignore", message="SyncDataCollector has been deprecated")
        return Experiment(task=task, algorithm_config=ac, model_config=model,
                          critic_model_config=critic, seed=cfg.seed, config=ec)


def n_iterations(cfg: MarlConfig) -> int:
    """Iterations of the run: its budget in whole episodes of every world."""
    per = cfg.n_worlds * cfg.game_config().max_cycles * cfg.game_config().n_predators
    return max(1, math.ceil(cfg.budget() / per))


def policy_weights(exp: Any) -> list[Any]:
    """The shared policy's layers as numpy arrays ``[w0, b0, w1, b1, ...]`` (``(out, in)``)."""
    sd = exp.group_policies["agents"].state_dict()
    layers = sorted({int(k.split(".")[-2]) for k in sd if k.endswith(".weight") and ".mlp.params." in k})
    out = []
    for i in layers:
        w = next(v for k, v in sd.items() if k.endswith(f".mlp.params.{i}.weight"))
        b = next(v for k, v in sd.items() if k.endswith(f".mlp.params.{i}.bias"))
        out += [w.detach().cpu().numpy().copy(), b.detach().cpu().numpy().copy()]
    return out


def current_team(exp: Any, cfg: MarlConfig, seed: int = 0) -> MarlTeam:
    """The policy being trained, as a numpy team (what the saved model will play)."""
    return MarlTeam(policy_weights(exp), "tanh", cfg.action_rule, seed)


def set_stage(exp: Any, cfg: MarlConfig, stage: Stage) -> None:
    """Make the training env play ``stage`` from its next step on."""
    from baselines.torchrl_env import game_of

    env = game_of(exp.collector.env)
    env.set_game(stage.config(cfg.game_config()))
    env.reward_mode = stage.reward or cfg.reward
    env.capture_bonus = float(stage.capture_bonus or 0.0)


def train_iteration(exp: Any, batch: Any) -> dict[str, float]:
    """One round of BenchMARL's training on a collected batch (its own loop's body)."""
    import torch

    stats: dict[str, float] = {}
    on_policy = exp.on_policy
    for group in exp.train_group_map:
        data = batch.exclude(*exp._get_excluded_keys(group)).to(exp.config.train_device)
        data = exp.algorithm.process_batch(group, data)
        if not exp.algorithm.has_rnn:
            data = data.reshape(-1)
        buf = exp.replay_buffers[group]
        buf.extend(data.to(buf.storage.device))
        n_mini = -(-exp.config.train_batch_size(on_policy) // exp.config.train_minibatch_size(on_policy))
        tds = [exp._optimizer_loop(group) for _ in range(exp.config.n_optimizer_steps(on_policy))
               for _ in range(n_mini)]
        td = torch.stack(tds).float().mean()
        stats.update({k: float(v) for k, v in td.items() if k.startswith("loss") and v.numel() == 1})
        # Exploration annealing (QMIX's epsilon-greedy layer), as BenchMARL's own loop does it.
        from tensordict.nn import TensorDictSequential

        explore = exp.group_policies[group]
        if isinstance(explore, TensorDictSequential):
            explore = explore[-1]
        if hasattr(explore, "step"):
            explore.step(batch.numel())
    exp.collector.update_policy_weights_()
    return stats


# -- checkpoints ---------------------------------------------------------------
def save_checkpoint(path: Path, exp: Any, cfg: MarlConfig, iteration: int, rows: list[dict],
                    cost: dict[str, float]) -> None:
    """Everything a bit-identical resume needs, written atomically."""
    import io

    import torch

    from baselines.torchrl_env import game_of

    world = game_of(exp.collector.env).world
    ck = {"format": "pursuit-marl-checkpoint", "config": cfg.to_dict(), "iteration": iteration,
          "experiment": exp.state_dict(), "torch_rng": torch.get_rng_state(),
          # BenchMARL's own state_dict leaves out the optimisers (Adam's moments).
          "optimizers": {g: {k: o.state_dict() for k, o in opts.items()}
                         for g, opts in exp.optimizers.items()},
          "world": {f.name: torch.from_numpy(getattr(world, f.name).view(
              "int64" if getattr(world, f.name).dtype.name == "uint64" else getattr(world, f.name).dtype
          ).copy()) for f in dataclasses.fields(world)},
          "rows": rows, "cost": cost}
    buf = io.BytesIO()
    torch.save(ck, buf)
    from pursuit_common.atomic import atomic_write

    atomic_write(path, "wb", lambda f: f.write(buf.getvalue()))


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A checkpoint written by :func:`save_checkpoint` (tensors and plain data only)."""
    import torch

    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - damaged or foreign file: one line
        raise ValueError(f"{path}: not a readable MARL checkpoint ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0][:200] if str(exc) else ''})") from None
    if not isinstance(ck, dict) or ck.get("format") != "pursuit-marl-checkpoint":
        raise ValueError(f"{path}: not a MARL checkpoint of this toolkit")
    for key, kind in (("config", dict), ("iteration", int), ("experiment", dict),
                      ("optimizers", dict), ("rows", list),
                      ("cost", dict), ("world", dict)):
        if not isinstance(ck.get(key), kind):
            raise ValueError(f"{path}: checkpoint field {key!r} must be a {kind.__name__}")
    return ck


def _restore_world(exp: Any, saved: dict[str, Any]) -> None:
    import numpy as np

    from baselines.torchrl_env import game_of
    from pursuit_env.core import WorldState

    env = game_of(exp.collector.env)
    arrays = {}
    for f in dataclasses.fields(WorldState):
        want = getattr(env.world, f.name)
        a = saved.get(f.name)
        if a is None or tuple(a.shape) != want.shape:
            raise ValueError(f"checkpoint world field {f.name!r} is missing or has the wrong shape")
        a = a.numpy()
        arrays[f.name] = a.view(np.uint64) if want.dtype == np.uint64 else a.astype(want.dtype)
    env.hold(WorldState(**arrays))
    exp.collector.reset()


# -- the run -------------------------------------------------------------------
def evaluate_team(team: MarlTeam, game: PursuitConfig, episodes: int, seed: int = EVAL_SEED
                  ) -> dict[str, float]:
    """Held-out team reward and capture rate of ``team`` on ``game``."""
    s = summarize(run_episodes(team, game, episodes=episodes, seed=seed, batch=500))
    return {"team_reward": s["team_reward"]["mean"], "capture_rate": s["captured"]["mean"]}


def train(cfg: MarlConfig, out: str | Path, resume: bool = False, progress: bool = True,
          log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train ``cfg`` into the folder ``out`` (see the module docstring); returns the summary."""
    import numba
    import torch

    out = Path(out)
    numba.set_num_threads(1)
    torch.set_num_threads(cfg.threads)
    stages = cfg.stages()
    total = n_iterations(cfg)
    per_stage = stage_steps(total, stages)
    bounds = [sum(per_stage[:k]) for k in range(len(stages))]
    game = cfg.game_config()
    agent_per_it = cfg.n_worlds * game.max_cycles * game.n_predators
    env_per_it = cfg.n_worlds * game.max_cycles

    def stage_of(it: int) -> int:
        return max(k for k in range(len(stages)) if bounds[k] <= it)

    ck_path = out / CHECKPOINT
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="benchmarl-") as scratch:
        start, rows, cost = 0, [], {"wall_seconds": 0.0, "cpu_seconds": 0.0}
        ck = load_checkpoint(ck_path) if resume else None
        if ck is not None and ck["config"] != cfg.to_dict():
            raise ValueError(f"{out}: the checkpoint was written by another configuration; "
                             "resume with the same settings")
        first = stage_of(ck["iteration"] if ck else 0)
        exp = make_experiment(cfg, stages[first], scratch)
        if ck is not None:
            exp.load_state_dict(ck["experiment"])
            for g, opts in exp.optimizers.items():
                for k, o in opts.items():
                    o.load_state_dict(ck["optimizers"][g][k])
            _restore_world(exp, ck["world"])
            torch.set_rng_state(ck["torch_rng"])
            start, rows, cost = ck["iteration"], list(ck["rows"]), dict(ck["cost"])
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2))
        t0, c0 = time.time(), time.process_time()
        last_ck = time.time()
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=total * agent_per_it, initial=start * agent_per_it, unit="agent-step",
                       unit_scale=True, desc=f"{cfg.algo} stage {first + 1}/{len(stages)}")
        iterator = iter(exp.collector)
        stage = first
        with StopSignals() as stop:
            for it in range(start, total):
                k = stage_of(it)
                if k != stage:
                    set_stage(exp, cfg, stages[k])
                    stage = k
                    if bar is not None:
                        bar.set_description(f"{cfg.algo} stage {k + 1}/{len(stages)}")
                batch = next(iterator)
                exp.total_frames += batch.numel()
                ret = float(batch.get(("next", "agents", "reward")).sum()) / cfg.n_worlds
                losses = train_iteration(exp, batch)
                exp.n_iters_performed += 1
                row: dict[str, Any] = {"iteration": it + 1, "stage": k, "env_steps": (it + 1) * env_per_it,
                                       "agent_steps": (it + 1) * agent_per_it,
                                       "wall_seconds": round(cost["wall_seconds"] + time.time() - t0, 2),
                                       "cpu_seconds": round(cost["cpu_seconds"] + time.process_time() - c0,
                                                            2),
                                       "train_return": round(ret, 4),
                                       **{key: round(v, 6) for key, v in losses.items()}}
                if (it + 1) % cfg.eval_every == 0 or it + 1 == total:
                    ev = evaluate_team(current_team(exp, cfg), game, cfg.eval_episodes)
                    row.update({f"eval_{key}": round(v, 4) for key, v in ev.items()})
                    if bar is not None:
                        bar.set_postfix(team_reward=f"{ev['team_reward']:.1f}",
                                        capture=f"{ev['capture_rate']:.0%}")
                rows.append(row)
                if bar is not None:
                    bar.update(agent_per_it)
                now = time.time()
                if stop.requested or now - last_ck >= cfg.checkpoint_seconds or it + 1 == total:
                    cost_now = {"wall_seconds": cost["wall_seconds"] + now - t0,
                                "cpu_seconds": cost["cpu_seconds"] + time.process_time() - c0}
                    save_checkpoint(ck_path, exp, cfg, it + 1, rows, cost_now)
                    atomic_write_csv(out / "metrics.csv", rows)
                    last_ck = now
                    if stop.requested:
                        if bar is not None:
                            bar.close()
                        raise RunInterrupted(
                            f"stopped by {signal.Signals(stop.requested).name}: checkpoint written "
                            f"at iteration {it + 1}; resume with: pursuit baseline train {cfg.algo} "
                            f"--out {out} --resume (and the same settings)", stop.requested)
        if bar is not None:
            bar.close()
        cost = {"wall_seconds": cost["wall_seconds"] + time.time() - t0,
                "cpu_seconds": cost["cpu_seconds"] + time.process_time() - c0}
        team = current_team(exp, cfg)
        weights = policy_weights(exp)
        exp.collector.shutdown()
    final = summarize(run_episodes(team, game, episodes=cfg.final_episodes, seed=EVAL_SEED, batch=500))
    training = {"algo": cfg.algo, "seed": cfg.seed, "env_steps": total * env_per_it,
                "agent_steps": total * agent_per_it, **{k: round(v, 2) for k, v in cost.items()},
                "config": cfg.to_dict()}
    save_policy(out, weights, algo=cfg.algo, activation="tanh", act=cfg.action_rule, config=game,
                training=training)
    summary = {"algo": cfg.algo, "seed": cfg.seed, "eval_episodes": cfg.final_episodes,
               "eval_seed": EVAL_SEED, "team_reward": final["team_reward"],
               "capture_rate": final["captured"], **{k: training[k] for k in
                                                      ("env_steps", "agent_steps", "wall_seconds",
                                                       "cpu_seconds")}}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    atomic_write_csv(out / "metrics.csv", rows)
    _plot(rows, out / "reward.png", f"{cfg.algo.upper()} seed {cfg.seed}",
          [bounds[k] * agent_per_it for k in range(1, len(stages))])
    return summary


def _plot(rows: list[dict[str, Any]], path: Path, title: str, stage_starts: list[int]) -> None:
    """Held-out team reward and capture rate against agent-steps; stage changes as lines."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ev = [r for r in rows if "eval_team_reward" in r]
    fig, ax = plt.subplots(figsize=(7, 4))
    if ev:
        x = [r["agent_steps"] for r in ev]
        ax.plot(x, [r["eval_team_reward"] for r in ev], label="team reward (held out)")
        ax2 = ax.twinx()
        ax2.plot(x, [100 * r["eval_capture_rate"] for r in ev], color="tab:orange",
                 label="capture rate %")
        ax2.set_ylabel("capture rate (%)")
        ax2.set_ylim(0, 100)
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", fontsize=8)
    for k, s in enumerate(stage_starts):
        ax.axvline(s, color="grey", ls="--", lw=1)
        ax.text(s, ax.get_ylim()[1], f" stage {k + 2}", va="top", fontsize=8, color="grey")
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("team reward")
    ax.set_title(title)
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)


__all__ = ["DEFAULT_AGENT_STEPS", "EVAL_SEED", "MarlConfig", "check_marl_config",
           "current_team", "evaluate_team", "make_experiment", "n_iterations", "policy_weights",
           "train", "train_iteration"]
