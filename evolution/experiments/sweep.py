"""A resumable sweep: the runs of many configurations, cut into chunks, spread
over workers, each finished chunk one compact file.

Folder layout (``--out DIR``)::

    DIR/sweep.json                   the sweep's identity (checked on restart)
    DIR/chunks/<config>/runs_000-009.npz   a finished chunk (skipped on restart)
    DIR/checkpoints/                 checkpoints of unfinished chunks
    DIR/...                          analysis outputs (see ``analysis``)

A restart with the same arguments skips every finished chunk and resumes the
others from their last checkpoint. The sweep's identity is its seed, runs,
generations, chunk size, snapshot and checkpoint settings and base config;
the experiment, the executor and the number of workers may change between
restarts (so ``fig9`` then ``all`` reuses Fig. 9's runs).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evolution.experiments import executors
from evolution.experiments.chunk import CHUNK_VERSION, ChunkTask
from evolution.experiments.configs import Setting, run_seed
from evolution.trainer import EvolveConfig
from pursuit_common import schema as S
from pursuit_common.atomic import atomic_savez, atomic_write_text
from pursuit_common.runfolder import Program

SWEEP_VERSION = 1
#: The per-run arrays of a finished chunk file, joined across chunks by :meth:`Sweep.load`.
CHUNK_ARRAYS = ("run_index", "run_seeds", "metrics", "best_team", "best_fitness", "snap_teams",
                "snap_fitness")
MANIFEST = "sweep.json"


def is_sweep_folder(out: Path) -> bool:
    """``out`` holds a sweep's ``sweep.json`` (readable as one): the sweep's own folder."""
    from evolution import files

    try:
        files.read_sweep_manifest(out / MANIFEST)
    except ValueError:
        return False
    return True


#: ``pursuit experiment ...`` as a :class:`~pursuit_common.runfolder.Program`: any file
#: names (the analysis outputs vary with the experiment), once ``sweep.json`` is there.
SWEEP_PROGRAM = Program("pursuit experiment", None, mine=is_sweep_folder, first=MANIFEST,
                        what="sweep")


@dataclass
class SweepSpec:
    """Identity of a sweep (everything that changes its numbers or its files).

    Attributes:
        runs: runs per configuration.
        generations: generations per run.
        seed: the sweep seed; run seeds derive from it (``configs.run_seed``).
        chunk_runs: runs per chunk (evolved in lockstep in one process).
        snapshots: best-genome snapshots per run (plus generation 0).
        snapshot_episodes: held-out episodes that pick each snapshot's best genome.
        checkpoint_every: generations between checkpoints.
        base: the base ``EvolveConfig`` as a dict (defaults unless the user gave one).
    """

    runs: int = 50
    generations: int = 20000
    seed: int = 0
    chunk_runs: int = 10
    snapshots: int = 20
    snapshot_episodes: int = 5
    checkpoint_every: int = 500
    base: dict[str, Any] = field(default_factory=lambda: EvolveConfig().to_dict())

    def __post_init__(self) -> None:
        for name, low in (("runs", 1), ("generations", 1), ("seed", 0), ("chunk_runs", 1),
                          ("snapshots", 1), ("snapshot_episodes", 1), ("checkpoint_every", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        EvolveConfig.from_dict(self.base)  # validate

    @property
    def snapshot_every(self) -> int:
        """Generations between snapshots."""
        return max(1, self.generations // self.snapshots)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (``sweep.json``)."""
        return {"version": SWEEP_VERSION, "runs": self.runs, "generations": self.generations,
                "seed": self.seed, "chunk_runs": self.chunk_runs, "snapshots": self.snapshots,
                "snapshot_episodes": self.snapshot_episodes,
                "checkpoint_every": self.checkpoint_every, "base": self.base}

    def evolve_config(self, s: Setting) -> EvolveConfig:
        """The full configuration of setting ``s`` in this sweep."""
        base = EvolveConfig.from_dict(self.base)
        cfg = s.evolve_config(base, self.generations)
        import dataclasses

        return dataclasses.replace(cfg, checkpoint_every=self.checkpoint_every)


def default_chunk_runs(runs: int) -> int:
    """Runs per chunk: 10 (lockstep batches of ~10 are fastest per core), fewer
    if that evens out the chunks."""
    n_chunks = math.ceil(runs / 10)
    return math.ceil(runs / n_chunks)


class Sweep:
    """The runs of ``settings`` under ``spec`` in folder ``out``."""

    def __init__(self, out: str | Path, spec: SweepSpec, settings: list[Setting]) -> None:
        self.out = Path(out)
        self.spec = spec
        self.settings = list(settings)
        if not self.settings:
            raise ValueError("no configurations to run")

    # -- layout ------------------------------------------------------------------
    def chunk_path(self, task: ChunkTask) -> Path:
        """Where the finished chunk ``task`` is written."""
        return self.out / "chunks" / f"{task.key}.npz"

    def tasks(self) -> list[ChunkTask]:
        """Every chunk of the sweep, configuration by configuration."""
        sp = self.spec
        out = []
        for s in self.settings:
            cfg = sp.evolve_config(s).to_dict()
            for lo in range(0, sp.runs, sp.chunk_runs):
                hi = min(sp.runs, lo + sp.chunk_runs)
                seeds = tuple(run_seed(sp.seed, s.name, i) for i in range(lo, hi))
                out.append(ChunkTask(
                    key=f"{s.name}/runs_{lo:03d}-{hi - 1:03d}", config=cfg, run_index=lo,
                    run_seeds=seeds, snapshot_every=sp.snapshot_every,
                    snapshot_episodes=sp.snapshot_episodes,
                    checkpoint_every=sp.checkpoint_every,
                    checkpoint_dir=str(self.out / "checkpoints"), threads=1))
        return out

    def check_manifest(self) -> None:
        """Write ``sweep.json``, or check that the existing one is this sweep."""
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / "sweep.json"
        mine = self.spec.to_dict()
        if path.exists():
            from evolution import files

            try:
                theirs = files.read_sweep_manifest(path)
            except ValueError as exc:
                raise ValueError(f"{exc}; use another --out") from None
            try:  # fields added to EvolveConfig since then take their defaults
                theirs["base"] = EvolveConfig.from_dict(theirs.get("base", {})).to_dict()
            except (TypeError, ValueError):
                pass
            diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
            if diff:
                hint = (f" (the base configuration differs: the project's defaults may have "
                        f"changed; pass --base {path} to continue with the sweep's own)"
                        if diff == ["base"] else "")
                raise ValueError(f"{self.out} holds a sweep with other settings (differs in "
                                 f"{diff}){hint}; restart with the same arguments or use "
                                 f"another --out")
        else:
            atomic_write_text(path, json.dumps(mine, indent=2, sort_keys=True) + "\n")

    def is_done(self, task: ChunkTask) -> bool:
        """The chunk's file exists and is this chunk (else it is redone)."""
        path = self.chunk_path(task)
        if not path.exists():
            return False
        try:
            with np.load(path, allow_pickle=False) as z:
                return (int(z["version"]) == CHUNK_VERSION
                        and tuple(z["run_seeds"].tolist()) == task.run_seeds
                        and z["metrics"].shape[1] == self.spec.generations)
        except Exception:  # noqa: BLE001 - a corrupt file is simply redone
            return False

    # -- running -----------------------------------------------------------------
    def run(self, executor: str = "local", workers: int = 1, address: str | None = None,
            progress: bool = True, threads: int = 1) -> dict[str, Any]:
        """Run every unfinished chunk; returns timing facts for ``summary.json``."""
        self.check_manifest()
        tasks = self.tasks()
        if threads != 1:
            tasks = [_with_threads(t, threads) for t in tasks]
        # Longest first, so the slow chunks do not run alone at the end while
        # the other workers idle (results do not depend on the order).
        todo = sorted((t for t in tasks if not self.is_done(t)), key=_relative_cost, reverse=True)
        runs_of = {t.key: len(t.run_seeds) for t in tasks}
        total_runs = sum(runs_of.values())
        done_runs = total_runs - sum(runs_of[t.key] for t in todo)
        g = self.spec.generations
        bar = _Bar(total_runs * g, done_runs * g, total_runs, done_runs, enabled=progress)
        t0 = time.perf_counter()

        def on_done(task: ChunkTask, result: dict[str, Any]) -> None:
            path = self.chunk_path(task)
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_savez(path, **result)
            paths = task.checkpoint_paths()
            for p in paths or ():
                if p.exists():
                    p.unlink()
            bar.runs_done(runs_of[task.key])

        try:
            executors.run(todo, on_done, executor, workers, bar.update, address)
        finally:
            bar.close()
        wall = time.perf_counter() - t0
        return {"chunks": len(tasks), "chunks_run": len(todo), "wall_s_this_call": wall,
                "run_generations_this_call": sum(runs_of[t.key] for t in todo) * g}

    # -- reading -----------------------------------------------------------------
    def load(self, setting: Setting) -> dict[str, Any]:
        """All finished runs of ``setting``, concatenated in run order."""
        from pursuit_common.schema import loads

        parts = []
        for t in self.tasks():
            if t.key.split("/")[0] != setting.name:
                continue
            path = self.chunk_path(t)
            if not path.exists():
                raise ValueError(f"chunk {t.key} is not finished; run the sweep first")
            part = S.read_npz(path)
            missing = [k for k in (*CHUNK_ARRAYS, "snap_generations", "genome_bits", "config",
                                   "wall_s") if k not in part]
            if missing:
                raise ValueError(f"chunk file {path} is missing {missing[0]!r} (damaged or "
                                 "written by another program); delete it and run the sweep "
                                 "again to redo that chunk")
            parts.append(part)
        cat = {k: np.concatenate([p[k] for p in parts]) for k in CHUNK_ARRAYS}
        cat["snap_generations"] = parts[0]["snap_generations"]
        cat["genome_bits"] = int(parts[0]["genome_bits"])
        cat["config"] = loads(str(parts[0]["config"]), f"chunk {setting.name}: config", dict)
        cat["wall_s"] = float(sum(float(p["wall_s"]) for p in parts))
        return cat


def _relative_cost(t: ChunkTask) -> float:
    """Estimated time per run of chunk ``t``, relative to a tournament's.

    Total competition replaces (and so re-decodes and replays with empty action
    caches) every genome each generation: about twice a tournament's time per
    run-generation here (``benchmarks/bench_evolution.py``). Team evaluation (20
    different networks in one world, so no per-class action cache) took about five
    times a class-evaluated tournament's time (``docs/experiments.md``, readings).
    """
    method = 2.0 if t.config.get("method") == "total" else 1.0
    return method * (5.0 if t.config.get("evaluation") == "team" else 1.0)


def _with_threads(t: ChunkTask, threads: int) -> ChunkTask:
    import dataclasses

    return dataclasses.replace(t, threads=threads)


class _Bar:
    """The sweep's progress bar: run-generations, runs done, rate and time left."""

    def __init__(self, total: int, initial: int, total_runs: int, done_runs: int,
                 enabled: bool = True) -> None:
        self.total_runs, self.done = total_runs, done_runs
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="gen", unit_scale=True,
                            desc="sweep", smoothing=0.05, dynamic_ncols=True,
                            disable=os.environ.get("PURSUIT_NO_PROGRESS") == "1")
            self._postfix()

    def _postfix(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"runs {self.done}/{self.total_runs}")

    def update(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def runs_done(self, n: int) -> None:
        self.done += n
        self._postfix()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
