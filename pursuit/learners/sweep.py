"""The comparison's tasks in one sweep folder, run on the experiment executors, skipped once
finished, and the per-run table they make.

Folder layout (``--out DIR``)::

    DIR/runs/<learner>_s<seed>/      each run's own folder (the learner's files, its checkpoint)
    DIR/logs/<learner>_s<seed>.log   its training command's output
    DIR/results/<learner>_s<seed>.json   its finished record (written last: the task is done)
    DIR/results/<learner>_s<seed>.npz    its per-episode held-out metrics
    DIR/runs.csv, runs.md            the per-run table
    DIR/curves.csv                   every run's learning-curve points

A task whose result file holds its identity (learner, seed, budget flags, evaluation) is not
run again, so a killed sweep started again redoes no finished run; an unfinished run resumes
from its own checkpoint where the learner keeps one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pursuit.learners import rings
from pursuit.learners.catalog import Learner
from pursuit.learners.rings import RING_FIELDS
from pursuit.learners.tasks import CURVE_COLUMNS, EPISODE_KEYS, LearnerTask, run_task
from pursuit_common.atomic import atomic_savez, atomic_write_csv, atomic_write_text
from pursuit_common.runfolder import Program

RUN_COLUMNS = ("learner", "label", "seed", "episodes", "team_reward", "team_reward_ci_low",
               "team_reward_ci_high", "capture_rate", "capture_rate_ci_low", "capture_rate_ci_high",
               "env_steps", "agent_steps", "gradient_updates", "evaluations", "cpu_seconds",
               "wall_seconds", "train_cpu_seconds", "train_wall_seconds", "eval_cpu_seconds",
               "load_start", "load_end", "numba_threads", "torch_threads", "cpu_count", *RING_FIELDS)


class SweepStopped(RuntimeError):
    """The sweep was stopped after ``stop_after`` tasks (a deterministic stand-in for a kill)."""



#: What the sweep writes directly in its folder.
SWEEP_FILES = ("runs", "logs", "results", "runs.csv", "runs.md", "curves.csv", "aggregates.csv",
               "aggregates.md", "probability_of_improvement.csv", "performance_profiles.csv",
               "performance_profiles.png", "sample_efficiency.csv", "sample_efficiency.png",
               "rings.csv", "rings.md")


def is_learners_folder(out: Path) -> bool:
    """``out``'s files of :data:`SWEEP_FILES` are a learners sweep's: its ``results/``
    records name their task (a folder of same-named tables without them is a user's)."""
    res = out / "results"
    if not res.exists():
        return not any((out / n).exists() for n in SWEEP_FILES)
    if not res.is_dir() or res.is_symlink():
        return False
    for path in sorted(res.glob("*.json"))[:1]:
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError):
            return False
        return isinstance(saved, dict) and isinstance(saved.get("task"), dict)
    return True


#: ``pursuit experiment learners`` as a folder-writing program (claimed, locked).
LEARNERS_PROGRAM = Program("pursuit experiment learners", SWEEP_FILES, mine=is_learners_folder,
                           first="results", what="sweep")

class LearnerSweep:
    """The tasks of ``plan`` (``(learner, seed)`` pairs) in folder ``out``."""

    def __init__(self, out: str | Path, plan: list[tuple[Learner, int]], tiny: bool = False,
                 episodes: int = 1000, eval_seed: int = 777, curve_episodes: int = 200,
                 threads: int = 1) -> None:
        if not plan:
            raise ValueError("no learners to run")
        self.out = Path(out)
        self.plan = list(plan)
        self.tiny, self.episodes, self.eval_seed = tiny, episodes, eval_seed
        self.curve_episodes, self.threads = curve_episodes, threads

    def tasks(self) -> list[LearnerTask]:
        """Every task, in table order."""
        out = []
        for who, seed in self.plan:
            key = f"{who.name}_s{seed}"
            out.append(LearnerTask(who, seed, str(self.out / "runs" / key),
                                   str(self.out / "logs" / f"{key}.log"), self.tiny, self.episodes,
                                   self.eval_seed, self.curve_episodes, self.threads))
        return out

    def result_path(self, task: LearnerTask) -> Path:
        """The task's finished record (its ``.npz`` beside it)."""
        return self.out / "results" / f"{task.key}.json"

    def is_done(self, task: LearnerTask) -> bool:
        """The task's record exists and is this task's (else it is run again)."""
        path = self.result_path(task)
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError):
            return False
        return (isinstance(saved, dict) and saved.get("task") == task.identity()
                and path.with_suffix(".npz").is_file())

    def run(self, executor: str = "local", workers: int = 1, address: str | None = None,
            stop_after: int | None = None) -> dict[str, Any]:
        """Run every unfinished task; returns ``{"tasks", "tasks_run", "ran"}``.

        ``stop_after`` raises :class:`SweepStopped` once that many tasks of this call are
        written (the tests' kill).
        """
        from evolution.experiments import executors

        tasks = self.tasks()
        todo = [t for t in tasks if not self.is_done(t)]
        ran: list[str] = []

        def on_done(task: LearnerTask, result: dict[str, Any]) -> None:
            path = self.result_path(task)
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_savez(path.with_suffix(".npz"), **result["episodes"])
            # The record goes last: its presence (with the task's identity) means done.
            atomic_write_text(path, json.dumps({"task": task.identity(), "record": result["record"],
                                                "curve": result["curve"]}, indent=1) + "\n")
            ran.append(task.key)
            if stop_after is not None and len(ran) >= stop_after:
                raise SweepStopped(f"stopped after {len(ran)} tasks")

        executors.run(todo, on_done, executor, workers, None, address, fn=run_task)
        return {"tasks": len(tasks), "tasks_run": len(todo), "ran": ran}

    def load(self) -> list[dict[str, Any]]:
        """Every finished task's ``{"record", "episodes", "curve"}``, in table order."""
        out = []
        for t in self.tasks():
            if not self.is_done(t):
                continue
            saved = json.loads(self.result_path(t).read_text())
            with np.load(self.result_path(t).with_suffix(".npz"), allow_pickle=False) as z:
                episodes = {k: z[k] for k in EPISODE_KEYS}
            out.append({"record": saved["record"], "episodes": episodes, "curve": saved["curve"]})
        return out

    def count_rings(self, log: Any = None) -> list[str]:
        """Count the rings of every finished task whose record lacks them and whose run folder
        still holds its team; returns the keys counted.

        The held-out episodes are replayed with the counter, and the count is kept only if the
        replay scores exactly the recorded team reward (else the folder holds another team).
        ``log(text)`` hears about each run counted or skipped.
        """
        from pursuit.learners.catalog import finished
        from pursuit.learners.tasks import evaluate
        from pursuit_common.stats import mean_ci

        filled = []
        for task in self.tasks():
            path = self.result_path(task)
            if not self.is_done(task):
                continue
            saved = json.loads(path.read_text())
            record = saved["record"]
            if rings.counted(record) or (task.learner.trained
                                         and not finished(task.learner, Path(task.folder))):
                continue
            metrics, _, ring = evaluate(task)
            # The same team on the same episodes scores the same, bit for bit (as run_task scores).
            score = float(mean_ci(metrics["team_reward"])[0])
            if score != record["team_reward"]:
                if log is not None:
                    log(f"{task.key}: {task.folder} holds another team (held-out team reward "
                        f"{score:.3f}, recorded {record['team_reward']:.3f}); its rings are not counted")
                continue
            record.update(ring)
            atomic_write_text(path, json.dumps(saved, indent=1) + "\n")
            filled.append(task.key)
            if log is not None:
                log(f"{task.key}: rings counted from {task.folder}")
        return filled

    def write_tables(self, results: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """``runs.csv``, ``runs.md``, ``rings.csv``, ``rings.md`` and ``curves.csv``; returns
        the per-run rows."""
        rows = [{k: r["record"].get(k) for k in RUN_COLUMNS} for r in results]
        atomic_write_csv(self.out / "runs.csv", rows)
        atomic_write_text(self.out / "runs.md", runs_markdown(rows))
        rings.write([r["record"] for r in results], self.out)
        points = [{"learner": r["record"]["label"], "seed": r["record"]["seed"],
                   **{k: p.get(k) for k in CURVE_COLUMNS}} for r in results for p in r["curve"]]
        if points:
            atomic_write_csv(self.out / "curves.csv", points)
        else:
            atomic_write_text(self.out / "curves.csv", ",".join(("learner", "seed", *CURVE_COLUMNS)) + "\n")
        return rows


def _fmt(v: Any, digits: int = 0) -> str:
    if v is None or v == "":
        return ""
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    return f"{v:,}" if isinstance(v, int) else str(v)


def _eat_share(r: dict[str, Any]) -> str:
    if r.get("ring_eat") is None:
        return ""
    return format(r["ring_eat"], ".0%") if r["ring_robot_steps"] else "no held ring"


def runs_markdown(rows: list[dict[str, Any]]) -> str:
    """The per-run table: held-out score with its 95% CI over episodes, and the run's costs."""
    head = ("| learner | seed | team reward [95% CI] | capture rate [95% CI] | env steps | "
            "agent-steps | gradient updates | GA evaluations | training CPU s | training wall s | "
            "load start / end | threads (numba, torch) | EAT share of held rings |")
    lines = [head, "|" + "|".join(["---"] * 13) + "|"]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['seed'] if r['env_steps'] is not None else ''} | "
            f"{r['team_reward']:.1f} [{r['team_reward_ci_low']:.1f}, {r['team_reward_ci_high']:.1f}] | "
            f"{r['capture_rate']:.3f} [{r['capture_rate_ci_low']:.3f}, {r['capture_rate_ci_high']:.3f}] | "
            f"{_fmt(r['env_steps'])} | {_fmt(r['agent_steps'])} | {_fmt(r['gradient_updates'])} | "
            f"{_fmt(r['evaluations'])} | {_fmt(r['cpu_seconds'], 1)} | {_fmt(r['wall_seconds'], 1)} | "
            f"{_fmt(r['load_start'], 2)} / {_fmt(r['load_end'], 2)} | "
            f"{r['numba_threads']}, {r['torch_threads']} | "
            f"{_eat_share(r)} |")
    episodes = sorted({r["episodes"] for r in rows})
    return ("Held-out score of every run (" + "/".join(map(str, episodes)) + " episodes; CI over "
            "episodes of that one trained team: Student t for team reward, Wilson for capture "
            "rate). Training CPU and wall seconds are the run's own record; load is the 1-minute "
            "load average when its task started and ended; the EAT share is the share of the "
            "robot-steps of held rings on which the ring's robots chose EAT (rings.md).\n\n"
            + "\n".join(lines) + "\n")
