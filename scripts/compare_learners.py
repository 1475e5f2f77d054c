"""Train (or reuse) every learner of the toolkit, then compare them all on the same held-out episodes.

    python scripts/compare_learners.py                  # every learner at its default budget (hours)
    python scripts/compare_learners.py --dry-run        # print the training commands, run nothing
    python scripts/compare_learners.py --tiny           # every learner at a tiny budget, temp folders

Each learner is trained by its own command, in a child process, into
``--runs DIR/<learner>_s<seed>`` (its log in ``DIR/logs/``): the scripted teams
(random, greedy, distributed, distributed nearest first; nothing to train),
``pursuit evolve`` (the GA default; ``--method cmaes``; ``--method map-elites``),
``pursuit baseline train ppo`` (warm-started by cloning the greedy script, and
``--warm-start none``), ``... dqn``, RLlib PPO (``examples/rllib_ppo.py``) and
``pursuit baseline train mappo|ippo|qmix``. A folder that holds a finished
model is reused; an interrupted GA or MARL run resumes from its checkpoint; any
other unfinished folder is trained again. Then:

- ``OUT/compare.md``, ``compare.csv``, ``compare.png``: ``pursuit compare`` of
  every team on ``--episodes`` episodes of the evaluation seed, with 95% CIs and
  each learner's training env-steps, agent-steps, wall and CPU seconds.
- ``OUT/sample_efficiency.png`` and ``.csv``: held-out team reward and capture
  rate against training env-steps and against training CPU seconds, the GA
  default beside every RL method, one line (mean) and band (min to max) over
  the seeds. The points: the GA's snapshots (``pursuit evolve
  --snapshot-every``) played here on ``--curve-episodes`` episodes of seed
  777; the SB3 runs' evaluations during training (``--eval-every``) and the
  MARL runs' own (``metrics.csv``), on episodes of the same seed. RLlib PPO logs
  no curve: its final score is one marker.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from baselines.compare import EVAL_SEED, compare  # noqa: E402
from pursuit_common.atomic import atomic_savefig, atomic_write_csv, atomic_write_text  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.evaluate import HELD_OUT_SEED  # noqa: E402

#: Seed of the learning curves' held-out episodes: the seed the MARL trainers and the SB3
#: ``--eval-every`` evaluations play (``baselines.sb3_agents.EVAL_SEED``).
CURVE_SEED = HELD_OUT_SEED
CURVE_COLUMNS = ("learner", "seed", "env_steps", "agent_steps", "wall_seconds", "cpu_seconds",
                 "eval_team_reward", "eval_capture_rate")

_GA_TINY = ["--generations", "4", "--restarts", "1", "--final-episodes", "2", "--eval-episodes", "4",
            "--episodes-per-generation", "2", "--curriculum", "none", "--checkpoint-every", "2"]
_MARL_TINY = ["--timesteps", "3200", "--n-worlds", "4", "--set", "minibatch_frames=40",
              "--set", "eval_every=1", "--set", "eval_episodes=8", "--set", "final_episodes=16",
              "--set", "hidden=[16]", "--set", "critic_hidden=[16]", "--set", "updates_per_iteration=2",
              "--set", "batch_frames=16"]
_PPO_TINY = ["--timesteps", "1600", "--n-worlds", "2", "--set", "n_steps=20", "--set", "batch_size=200",
             "--set", "warm_start_episodes=8", "--eval-every", "800", "--eval-episodes", "8"]


@dataclass(frozen=True)
class Learner:
    """One row group of the comparison.

    Attributes:
        name: the ``--learners`` name and the run folders' prefix.
        label: the table's row name (``seed S`` is appended for trained learners).
        team: the team spec of a scripted learner (nothing to train); ``None`` for a
            trained one.
        kind: ``"evolve"``, ``"sb3"``, ``"rllib"`` or ``"marl"`` (how it trains,
            resumes and logs its curve).
        args: the training command's own flags at the default budget.
        tiny: the flags that replace the budget under ``--tiny``.
        variant: seeded by ``--variant-seeds`` (else ``--seeds``).
        curve: drawn in the sample-efficiency figure.
    """

    name: str
    label: str
    team: str | None = None
    kind: str = ""
    args: tuple[str, ...] = ()
    tiny: tuple[str, ...] = ()
    variant: bool = False
    curve: bool = False


LEARNERS: tuple[Learner, ...] = (
    Learner("random", "random", team="random"),
    Learner("greedy", "greedy", team="greedy"),
    Learner("distributed", "distributed", team="distributed"),
    Learner("distributed_nearest", "distributed (nearest first)", team="distributed:nearest"),
    # 6,000 generations; 24 snapshots
    Learner("ga", "GA default", kind="evolve", args=("--snapshot-every", "250"),
            tiny=(*_GA_TINY, "--snapshot-every", "2"), curve=True),
    # cmaes scales its generations to the default's episode budget: 600
    Learner("cmaes", "GA cmaes", kind="evolve", args=("--method", "cmaes", "--snapshot-every", "25"),
            tiny=("--method", "cmaes", "--population", "20", *_GA_TINY, "--snapshot-every", "2"),
            variant=True),
    Learner("map_elites", "GA map-elites", kind="evolve",
            args=("--method", "map-elites", "--snapshot-every", "250"),
            tiny=("--method", "map-elites", *_GA_TINY, "--snapshot-every", "2"), variant=True),
    # 4,000,000 agent-steps; a rollout is 25,600
    Learner("ppo", "SB3 PPO (greedy warm start)", kind="sb3", args=("ppo", "--eval-every", "204800"),
            tiny=("ppo", *_PPO_TINY), curve=True),
    Learner("ppo_scratch", "SB3 PPO from scratch", kind="sb3",
            args=("ppo", "--warm-start", "none", "--eval-every", "204800"),
            tiny=("ppo", "--warm-start", "none", *_PPO_TINY), curve=True),
    # 1,000,000 agent-steps
    Learner("dqn", "SB3 DQN", kind="sb3", args=("dqn", "--eval-every", "50000"),
            tiny=("dqn", "--timesteps", "800", "--n-worlds", "1", "--set", "learning_starts=100",
                  "--set", "buffer_size=1000", "--set", "batch_size=32", "--eval-every", "400",
                  "--eval-episodes", "8"), curve=True),
    # 1,000,000 agent-steps (a quarter of SB3 PPO's budget: RLlib's per-agent-dict sampling
    # is about 25 times slower per step on 2 cores), sampled by 2 env runners (Ray actors);
    # a sampling round may wait 10 minutes, as the other learners' processes share the cores
    Learner("rllib_ppo", "RLlib PPO", kind="rllib",
            args=("--timesteps", "1000000", "--sample-timeout", "600"),
            tiny=("--timesteps", "800", "--env-runners", "0", "--set", "train_batch_size=100",
                  "--set", "minibatch_size=100"), variant=True, curve=True),
    Learner("mappo", "MAPPO", kind="marl", args=("mappo",), tiny=("mappo", *_MARL_TINY), curve=True),
    Learner("ippo", "IPPO", kind="marl", args=("ippo",), tiny=("ippo", *_MARL_TINY), curve=True),
    Learner("qmix", "QMIX", kind="marl", args=("qmix",), tiny=("qmix", *_MARL_TINY), curve=True),
)
BY_NAME = {learner.name: learner for learner in LEARNERS}


class UsageError(Exception):
    """Bad input: one line on stderr, exit code 2."""


class TrainingFailed(Exception):
    """A learner's training command failed: one line naming it and its log, exit code 1."""


# -- training ------------------------------------------------------------------------------------
def finished(learner: Learner, folder: Path) -> bool:
    """Whether ``folder`` holds the learner's finished model (then it is reused)."""
    files = {"evolve": ("summary.json", "team.npz"), "sb3": ("model.json", "model.zip"),
             "rllib": ("rllib.json",), "marl": ("summary.json", "model.json", "model.npz")}
    return all((folder / f).is_file() for f in files[learner.kind])


def train_command(learner: Learner, seed: int, folder: Path, tiny: bool) -> list[str]:
    """The command that trains (or resumes) ``learner`` with ``seed`` into ``folder``."""
    pursuit = [sys.executable, "-m", "pursuit.cli"]
    flags = list(learner.tiny if tiny else learner.args)
    if learner.kind == "evolve":
        if (folder / "checkpoint.npz").is_file():  # interrupted: resume with its saved settings
            return [*pursuit, "evolve", "--resume", str(folder), "--no-progress", "--no-gif",
                    *_pick(flags, "--snapshot-every", "--eval-episodes")]
        return [*pursuit, "evolve", *flags, "--seed", str(seed), "--out", str(folder),
                "--no-progress", "--no-gif"]
    if learner.kind == "sb3":
        return [*pursuit, "baseline", "train", *flags, "--seed", str(seed), "--out", str(folder),
                "--no-progress", "--force"]
    if learner.kind == "marl":
        again = ["--resume", "--force"] if (folder / "checkpoint.pt").is_file() else ["--force"]
        return [*pursuit, "baseline", "train", *flags, "--seed", str(seed), "--out", str(folder),
                "--no-progress", *again]
    if learner.kind == "rllib":
        return [sys.executable, str(ROOT / "examples" / "rllib_ppo.py"), *flags, "--seed", str(seed),
                "--out", str(folder)]
    raise ValueError(f"learner {learner.name} has no training command")


def _pick(flags: list[str], *names: str) -> list[str]:
    """The ``--name value`` pairs of ``flags`` named in ``names``."""
    out = []
    for k, f in enumerate(flags[:-1]):
        if f in names:
            out += [f, flags[k + 1]]
    return out


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


def train_all(plan: list[tuple[Learner, int]], runs: Path, tiny: bool, dry_run: bool,
              log: Callable[[str], None] = print) -> None:
    """Train every ``(learner, seed)`` of ``plan`` whose folder is not finished, one at a time."""
    for learner, seed in plan:
        if learner.team is not None:
            continue  # scripted: nothing to train
        folder = runs / f"{learner.name}_s{seed}"
        if finished(learner, folder):
            log(f"{learner.name} seed {seed}: reusing {folder}")
            continue
        cmd = train_command(learner, seed, folder, tiny)
        if dry_run:
            log(" ".join(cmd))
            continue
        logfile = runs / "logs" / f"{learner.name}_s{seed}.log"
        logfile.parent.mkdir(parents=True, exist_ok=True)
        log(f"{learner.name} seed {seed}: training into {folder} (log: {logfile})")
        t0 = time.time()
        with open(logfile, "a") as f:
            f.write("$ " + " ".join(cmd) + "\n")
            f.flush()
            rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT,
                                env=_child_env()).returncode
        if rc != 0 or not finished(learner, folder):
            raise TrainingFailed(f"{learner.name} seed {seed} failed (exit code {rc}); "
                                 f"see {logfile}")
        log(f"{learner.name} seed {seed}: done in {time.time() - t0:.0f} s")


# -- the comparison ---------------------------------------------------------------------------------
def team_specs(plan: list[tuple[Learner, int]], runs: Path) -> list[str]:
    """``LABEL=spec`` of every team, in table order."""
    specs = []
    for learner, seed in plan:
        if learner.team is not None:
            specs.append(f"{learner.label}={learner.team}")
        else:
            specs.append(f"{learner.label} seed {seed}={runs / f'{learner.name}_s{seed}'}")
    return specs


def compare_all(plan: list[tuple[Learner, int]], runs: Path, out: Path, episodes: int,
                seed: int) -> list[dict[str, Any]]:
    """``pursuit compare`` of every team (RLlib checkpoints are trusted: this script made them)."""
    from pursuit.teams import resolve_teams

    cfg = PursuitConfig()
    teams, costs = resolve_teams(team_specs(plan, runs), cfg, seed=0, trust_model=True)
    return compare(teams, cfg, episodes, seed, out, costs)


# -- the learning curves ----------------------------------------------------------------------------
def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) else None


def curve_of(learner: Learner, folder: Path, episodes: int) -> list[dict[str, Any]]:
    """One run's held-out learning curve: rows of :data:`CURVE_COLUMNS` (less learner and seed)."""
    import json

    if learner.kind == "evolve":
        from evolution.run import read_snapshots
        from evolution.teams import EvolvedTeam
        from pursuit_env.evaluate import run_episodes, summarize

        rows = []
        for snap in read_snapshots(folder):
            team = EvolvedTeam.load(snap["path"])
            s = summarize(run_episodes(team, team.env, episodes, seed=CURVE_SEED))
            rows.append({**{k: snap.get(k) for k in ("env_steps", "agent_steps", "wall_seconds",
                                                      "cpu_seconds")},
                         "eval_team_reward": s["team_reward"]["mean"],
                         "eval_capture_rate": s["captured"]["mean"]})
        return rows
    if learner.kind in ("sb3", "marl"):
        path = folder / "metrics.csv"
        if not path.is_file():
            return []
        total: dict[str, Any] = {}
        if learner.kind == "marl":
            # The MARL metrics rows carry no clock: each row gets the run's wall / CPU seconds in
            # proportion to its agent-steps (every iteration does the same work).
            total = json.loads((folder / "summary.json").read_text())
        rows = []
        for r in _read_csv(path):
            reward, rate = _num(r.get("eval_team_reward")), _num(r.get("eval_capture_rate"))
            if reward is None or rate is None:
                continue
            row = {"env_steps": int(r["env_steps"]), "agent_steps": int(r["agent_steps"]),
                   "eval_team_reward": reward, "eval_capture_rate": rate}
            for k in ("wall_seconds", "cpu_seconds"):
                row[k] = _num(r.get(k))
                if row[k] is None and _num(total.get(k)) and _num(total.get("agent_steps")):
                    row[k] = float(total[k]) * row["agent_steps"] / float(total["agent_steps"])
            rows.append(row)
        return rows
    return []


def curves(plan: list[tuple[Learner, int]], runs: Path, episodes: int,
           table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every curve point of the figure's learners; a learner without a logged curve (RLlib PPO)
    gets its table row as one point."""
    points: list[dict[str, Any]] = []
    rows = {r["team"]: r for r in table}
    for learner, seed in plan:
        if not learner.curve:
            continue
        got = curve_of(learner, runs / f"{learner.name}_s{seed}", episodes)
        if not got:
            r = rows.get(f"{learner.label} seed {seed}")
            if r is None or r.get("env_steps") is None:
                continue
            got = [{"env_steps": r["env_steps"], "agent_steps": r["agent_steps"],
                    "wall_seconds": r.get("wall_seconds"), "cpu_seconds": r.get("cpu_seconds"),
                    "eval_team_reward": r["team_reward"], "eval_capture_rate": r["capture_rate"]}]
        points += [{"learner": learner.label, "seed": seed, **p} for p in got]
    return points


def _band(runs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """(x, mean, low, high) over the seeds' curves, on a common x grid in their shared range."""
    if len(runs) == 1:
        x, y = runs[0]
        return x, y, y, y
    lo, hi = max(x[0] for x, _ in runs), min(x[-1] for x, _ in runs)
    if hi <= lo:  # the seeds' ranges do not overlap: the pooled points, in order
        x = np.concatenate([x for x, _ in runs])
        y = np.concatenate([y for _, y in runs])
        order = np.argsort(x)
        return x[order], y[order], y[order], y[order]
    grid = np.unique(np.concatenate([x[(x >= lo) & (x <= hi)] for x, _ in runs]))
    ys = np.array([np.interp(grid, x, y) for x, y in runs])
    return grid, ys.mean(axis=0), ys.min(axis=0), ys.max(axis=0)


def plot_sample_efficiency(points: list[dict[str, Any]], table: list[dict[str, Any]],
                           path: Path, curve_episodes: int) -> None:
    """2 x 2 panels: team reward (top) and capture rate (bottom) against env-steps (left) and
    CPU seconds (right), log x; mean line and min-max band over seeds; scripted teams dashed."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5), squeeze=False)
    learners = list(dict.fromkeys(p["learner"] for p in points))
    colors = plt.get_cmap("tab10")(np.arange(max(1, len(learners))) % 10)
    for col, xkey, xlabel in ((0, "env_steps", "training env steps"),
                              (1, "cpu_seconds", "training CPU seconds")):
        for row, ykey, ylabel in ((0, "eval_team_reward", "held-out team reward"),
                                  (1, "eval_capture_rate", "held-out capture rate")):
            ax = axes[row, col]
            for color, name in zip(colors, learners, strict=False):
                seeds: dict[int, list[tuple[float, float]]] = {}
                for p in points:
                    x, y = _num(p.get(xkey)), _num(p.get(ykey))
                    if p["learner"] == name and x is not None and x > 0 and y is not None:
                        seeds.setdefault(p["seed"], []).append((x, y))
                per_seed = []
                for xy in seeds.values():
                    a = np.array(sorted(xy))
                    per_seed.append((a[:, 0], a[:, 1]))
                if not per_seed:
                    continue
                n = len(per_seed)
                label = f"{name} ({n} seed{'s' if n > 1 else ''})"
                if all(len(x) == 1 for x, _ in per_seed):  # final scores only
                    xs = [x[0] for x, _ in per_seed]
                    ys = [y[0] for _, y in per_seed]
                    ax.scatter(xs, ys, color=color, marker="D", s=30, label=label, zorder=3)
                    continue
                x, mean, low, high = _band(per_seed)
                ax.plot(x, mean, color=color, lw=1.8, label=label)
                if n > 1:
                    ax.fill_between(x, low, high, color=color, alpha=0.2, lw=0)
            key = "team_reward" if ykey == "eval_team_reward" else "capture_rate"
            for r, ls in zip((r for r in table if r.get("env_steps") is None),
                             ("-", "--", "-.", ":"), strict=False):
                ax.axhline(r[key], color="grey", ls=ls, lw=1, label=f"{r['team']} (scripted)")
            ax.set_xscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if ykey == "eval_capture_rate":
                ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"Held-out score against training cost ({curve_episodes} episodes of seed "
                 f"{CURVE_SEED} per point; line: mean over seeds, band: min to max; "
                 "diamonds: final score only)", fontsize=9)
    fig.tight_layout(rect=(0, 0.1, 1, 0.97))
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


# -- the command line -------------------------------------------------------------------------------
def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated seeds, got {text!r}") from None
    if not seeds or any(s < 0 or s >= 2**32 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds in 0..2^32-1, got {text!r}")
    return seeds


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The script's flags."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=Path, default=None,
                   help="folder of the learners' runs (default runs/compare_learners; a new "
                        "temporary folder with --tiny)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder of the comparison and the figure (default docs/baselines_compare; "
                        "the runs folder's compare/ with --tiny)")
    p.add_argument("--learners", default=",".join(BY_NAME),
                   help=f"comma-separated learners, in table order (default: all: {','.join(BY_NAME)})")
    p.add_argument("--seeds", type=_seeds, default=[0, 1, 2],
                   help="seeds of the GA default, SB3 and MARL learners (default 0,1,2)")
    p.add_argument("--variant-seeds", type=_seeds, default=[0],
                   help="seeds of cmaes, map-elites and RLlib PPO (default 0)")
    p.add_argument("--episodes", type=_positive, default=None,
                   help="episodes per team in the comparison (default 1000; 20 with --tiny)")
    p.add_argument("--seed", type=int, default=EVAL_SEED,
                   help=f"evaluation seed of the comparison (default {EVAL_SEED})")
    p.add_argument("--curve-episodes", type=_positive, default=None,
                   help="episodes per GA snapshot on the curve (default 200, as the RL runs' own "
                        "evaluations; 8 with --tiny)")
    p.add_argument("--tiny", action="store_true",
                   help="every learner at a tiny budget (seconds each), for a test of the whole "
                        "pipeline; its numbers mean nothing")
    p.add_argument("--dry-run", action="store_true", help="print the training commands, run nothing")
    return p


def plan_of(names: list[str], seeds: list[int], variant_seeds: list[int]) -> list[tuple[Learner, int]]:
    """``(learner, seed)`` pairs in table order (scripted learners once, seed 0)."""
    plan = []
    for name in names:
        learner = BY_NAME[name]
        if learner.team is not None:
            plan.append((learner, 0))
        else:
            plan += [(learner, s) for s in (variant_seeds if learner.variant else seeds)]
    return plan


def main(argv: list[str] | None = None) -> int:
    """Train what is missing, compare, draw; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        names = [n.strip() for n in args.learners.split(",") if n.strip()]
        unknown = [n for n in names if n not in BY_NAME]
        if unknown or not names:
            raise UsageError(f"--learners: unknown learner(s) {unknown or '(none given)'}; "
                             f"allowed: {', '.join(BY_NAME)}")
        if len(set(names)) != len(names):
            raise UsageError("--learners: a learner is named twice")
        if not 0 <= args.seed < 2**63:
            raise UsageError(f"--seed must be in 0..2^63-1, got {args.seed}")
        runs = args.runs or (Path(tempfile.mkdtemp(prefix="compare-learners-")) if args.tiny
                             else ROOT / "runs" / "compare_learners")
        out = args.out or (runs / "compare" if args.tiny else ROOT / "docs" / "baselines_compare")
        episodes = args.episodes or (20 if args.tiny else 1000)
        curve_episodes = args.curve_episodes or (8 if args.tiny else 200)
        plan = plan_of(names, args.seeds, args.variant_seeds)
        runs.mkdir(parents=True, exist_ok=True)
        train_all(plan, runs, args.tiny, args.dry_run)
        if args.dry_run:
            return 0
        table = compare_all(plan, runs, out, episodes, args.seed)
        points = curves(plan, runs, curve_episodes, table)
        if points:
            atomic_write_csv(out / "sample_efficiency.csv",
                             [{k: p.get(k) for k in CURVE_COLUMNS} for p in points])
        else:
            atomic_write_text(out / "sample_efficiency.csv", ",".join(CURVE_COLUMNS) + "\n")
        plot_sample_efficiency(points, table, out / "sample_efficiency.png", curve_episodes)
    except (UsageError, ValueError, OSError) as exc:
        print(f"compare_learners: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except TrainingFailed as exc:
        print(f"compare_learners: error: {exc}", file=sys.stderr)
        return 1
    print((out / "compare.md").read_text(), end="")
    print(f"wrote {out / 'compare.md'}, compare.csv, compare.png, sample_efficiency.png and "
          f"sample_efficiency.csv ({len(table)} teams, {len(points)} curve points; runs in {runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
