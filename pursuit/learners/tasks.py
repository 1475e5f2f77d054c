"""One task of the comparison: train one (learner, seed) into its run folder, score it on the
held-out episodes, count its costs and read its learning curve.

:func:`run_task` is what the executors run (in this process, a spawned worker or a Ray task).
It trains in a child process (:mod:`pursuit.learners.child`) with ``NUMBA_NUM_THREADS``,
``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` and torch's threads set to ``task.threads``, and
measures that child's CPU seconds from the kernel's accounting (``wait4``); a run folder that
already holds a finished model is scored without training again, and an interrupted GA or MARL
run resumes from its checkpoint.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pursuit.learners.catalog import ROOT, Learner, finished, train_command

#: Per-episode arrays kept for every run (``results/<learner>_s<seed>.npz``).
EPISODE_KEYS = ("team_reward", "captured", "captured_steps", "capture_events")
#: Seconds an interrupted trainer gets to write its checkpoint before it is killed.
STOP_GRACE_S = 120.0
CURVE_COLUMNS = ("env_steps", "agent_steps", "wall_seconds", "cpu_seconds", "eval_team_reward",
                 "eval_capture_rate")


class TrainingFailed(RuntimeError):
    """A learner's training command failed (the message names the task and its log)."""


@dataclass(frozen=True)
class LearnerTask:
    """One (learner, seed) of a comparison sweep.

    Attributes:
        learner: what trains.
        seed: its training seed (scripted teams: 0).
        folder: its run folder.
        log: the training command's output file.
        tiny: train at the learner's tiny budget.
        episodes, eval_seed: the held-out evaluation (``pursuit_env.evaluate``'s protocol; the
            team's own random choices are seeded with ``eval_seed`` too, as ``pursuit eval``
            does).
        curve_episodes: episodes per GA snapshot on the learning curve (same seed).
        threads: numba and torch threads of the task's processes.
    """

    learner: Learner
    seed: int
    folder: str
    log: str
    tiny: bool
    episodes: int
    eval_seed: int
    curve_episodes: int
    threads: int = 1

    @property
    def key(self) -> str:
        """``<learner>_s<seed>``: the name of its run folder and result files."""
        return f"{self.learner.name}_s{self.seed}"

    def identity(self) -> dict[str, Any]:
        """What makes its numbers (a result file with another identity is redone)."""
        return {"learner": self.learner.name, "kind": self.learner.kind, "seed": self.seed,
                "args": list(self.learner.tiny if self.tiny else self.learner.args),
                "tiny": self.tiny, "episodes": self.episodes, "eval_seed": self.eval_seed,
                "team_seed": "eval_seed",
                "curve_episodes": self.curve_episodes, "threads": self.threads}


def thread_env(threads: int) -> dict[str, str]:
    """The environment of a training child: the project on its path, every pool at ``threads``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "PURSUIT_TORCH_THREADS"):
        env[k] = str(threads)
    env["PURSUIT_NO_PROGRESS"] = "1"
    env["PURSUIT_DIE_WITH_PARENT"] = "1"
    return env


def _limit_here(threads: int) -> None:
    """This process's pools (the evaluation's numba kernels, a loaded torch policy)."""
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


def train(task: LearnerTask) -> dict[str, float]:
    """Train (or resume) the task's run unless its folder is finished; returns this call's
    ``train_cpu_seconds`` (the child's, kernel-accounted) and ``train_wall_seconds``."""
    who, folder = task.learner, Path(task.folder)
    if not who.trained or finished(who, folder):
        return {"train_cpu_seconds": 0.0, "train_wall_seconds": 0.0}
    cmd = train_command(who, task.seed, folder, task.tiny)
    log = Path(task.log)
    log.parent.mkdir(parents=True, exist_ok=True)
    folder.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(log, "a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT,
                                env=thread_env(task.threads))
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        except BaseException:
            # Interrupted: ask the trainer to checkpoint and stop (SIGTERM: a second SIGINT,
            # after the terminal's, would make it stop at once without one), then insist.
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=STOP_GRACE_S)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            raise
        proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not finished(who, folder):
        raise TrainingFailed(f"{who.name} seed {task.seed} failed (exit code {proc.returncode}); "
                             f"see {log}")
    return {"train_cpu_seconds": usage.ru_utime + usage.ru_stime, "train_wall_seconds": wall}


def _spec(task: LearnerTask) -> str:
    return task.learner.args[0] if not task.learner.trained else task.folder


def evaluate(task: LearnerTask) -> tuple[dict[str, np.ndarray], Any, dict[str, Any]]:
    """The per-episode metrics of the task's team on the held-out episodes, its Team, and
    what the robots of its held rings did on them (:data:`pursuit.learners.rings.RING_FIELDS`)."""
    from pursuit.learners import rings
    from pursuit.teams import resolve
    from pursuit_env.config import PursuitConfig
    from pursuit_env.evaluate import run_episodes
    from pursuit_env.ring import RingCounter, ring_summary

    # Trusted: this sweep made the models (an RLlib checkpoint loads through pickle). The
    # team's own random choices (ties, a scripted team's draws) take the evaluation seed, as
    # in ``pursuit eval``, so a run's score here is the one ``pursuit eval`` prints.
    team = resolve(_spec(task), PursuitConfig(), seed=task.eval_seed, trust_model=True)
    _limit_here(task.threads)
    counter = RingCounter(team.config)
    metrics = run_episodes(team.policy, team.config, task.episodes, seed=task.eval_seed,
                           on_step=counter)
    return metrics, team, rings.fields(ring_summary(counter, team.config, task.episodes))


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _sb3_updates(folder: Path) -> int | None:
    """Gradient steps of an SB3 model, from its saved counters (PPO counts epochs: times
    the minibatches per rollout)."""
    try:
        with zipfile.ZipFile(folder / "model.zip") as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    n = data.get("_n_updates")
    if not isinstance(n, int):
        return None
    if isinstance(data.get("n_epochs"), int) and isinstance(data.get("n_steps"), int):
        rollout = data["n_steps"] * int(data.get("n_envs", 1))
        return n * math.ceil(rollout / max(1, int(data.get("batch_size", rollout))))
    return n


def _marl_updates(folder: Path, max_cycles: int) -> int | None:
    """Gradient steps of a MARL run from its configuration: per iteration (one episode of
    every world), ``epochs`` passes of minibatches (PPO-style) or ``updates_per_iteration``."""
    try:
        training = json.loads((folder / "model.json").read_text())["training"]
        cfg, env_steps = training["config"], int(training["env_steps"])
        frames = int(cfg["n_worlds"]) * max_cycles
        iterations = env_steps // frames
        if "epochs" in cfg and str(cfg.get("algo")) in ("mappo", "ippo"):
            per = int(cfg["epochs"]) * math.ceil(frames / min(int(cfg["minibatch_frames"]), frames))
        else:
            per = int(cfg["updates_per_iteration"])
    except (OSError, KeyError, ValueError, TypeError):
        return None
    return iterations * per


def counts(task: LearnerTask, team: Any) -> dict[str, Any]:
    """Hardware-free counts and the run's own recorded training cost."""
    cost = dict(team.cost or {})
    folder, kind = Path(task.folder), task.learner.kind
    out: dict[str, Any] = {k: cost.get(k) for k in ("env_steps", "agent_steps", "wall_seconds",
                                                    "cpu_seconds")}
    out["gradient_updates"] = (_sb3_updates(folder) if kind == "sb3" else
                               _marl_updates(folder, team.config.max_cycles) if kind == "marl" else None)
    # The GA's evaluations: the training episodes its teams played (all restarts).
    steps = out["env_steps"]
    out["evaluations"] = int(steps) // team.config.max_cycles if kind == "evolve" and steps else None
    return out


def curve(task: LearnerTask) -> list[dict[str, Any]]:
    """The run's learning curve: rows of :data:`CURVE_COLUMNS` in training order.

    The GA's points are its snapshots played here on ``curve_episodes`` episodes of the
    evaluation seed; the SB3 and MARL points are the runs' own evaluations during training
    (``metrics.csv``, on episodes of the same seed). A MARL row without a clock gets the run's
    wall and CPU seconds in proportion to its agent-steps (every iteration does the same work).
    """
    who, folder = task.learner, Path(task.folder)
    if who.kind == "evolve":
        from evolution.run import read_snapshots
        from evolution.teams import EvolvedTeam
        from pursuit_env.evaluate import run_episodes

        rows = []
        for snap in read_snapshots(folder):
            team = EvolvedTeam.load(snap["path"])
            m = run_episodes(team, team.env, task.curve_episodes, seed=task.eval_seed)
            rows.append({**{k: snap.get(k) for k in CURVE_COLUMNS[:4]},
                         "eval_team_reward": float(m["team_reward"].mean()),
                         "eval_capture_rate": float(m["captured"].mean())})
        return rows
    path = folder / "metrics.csv"
    if who.kind not in ("sb3", "marl") or not path.is_file():
        return []
    total = json.loads((folder / "summary.json").read_text()) if who.kind == "marl" else {}
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            reward, rate = _num(r.get("eval_team_reward")), _num(r.get("eval_capture_rate"))
            if reward is None or rate is None:
                continue
            row: dict[str, Any] = {"env_steps": int(r["env_steps"]), "agent_steps": int(r["agent_steps"]),
                                   "eval_team_reward": reward, "eval_capture_rate": rate}
            for k in ("wall_seconds", "cpu_seconds"):
                row[k] = _num(r.get(k))
                if row[k] is None and _num(total.get(k)) and _num(total.get("agent_steps")):
                    row[k] = float(total[k]) * row["agent_steps"] / float(total["agent_steps"])
            rows.append(row)
    return rows


def run_task(task: LearnerTask, progress: Any = None) -> dict[str, Any]:
    """Train, score and describe one run; returns ``{"record", "episodes", "curve"}``."""
    from pursuit_common.stats import mean_ci, wilson_ci

    load_start = os.getloadavg()
    c0, t0 = time.process_time(), time.perf_counter()
    trained = train(task)
    c1 = time.process_time()
    metrics, team, ring = evaluate(task)
    points = curve(task)
    reward, captured = metrics["team_reward"], metrics["captured"]
    r_m, r_lo, r_hi = (float(v) for v in mean_ci(reward))
    c_m, c_lo, c_hi = (float(v) for v in wilson_ci(captured))
    record = {
        "learner": task.learner.name, "label": task.learner.label, "kind": task.learner.kind,
        "seed": task.seed, "episodes": int(len(reward)), "eval_seed": task.eval_seed,
        "team_reward": r_m, "team_reward_ci_low": r_lo, "team_reward_ci_high": r_hi,
        "capture_rate": c_m, "capture_rate_ci_low": c_lo, "capture_rate_ci_high": c_hi,
        **counts(task, team), **trained, **ring,
        "eval_cpu_seconds": time.process_time() - c1,
        "task_wall_seconds": time.perf_counter() - t0, "task_own_cpu_seconds": time.process_time() - c0,
        "load_start": round(load_start[0], 2), "load_end": round(os.getloadavg()[0], 2),
        "numba_threads": task.threads, "torch_threads": task.threads, "cpu_count": os.cpu_count(),
        "folder": task.folder,
    }
    if progress is not None:
        progress(1)
    return {"record": record, "episodes": {k: np.asarray(metrics[k]) for k in EPISODE_KEYS},
            "curve": points}
