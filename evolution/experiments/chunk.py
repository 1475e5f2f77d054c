"""One unit of sweep work: some runs of one configuration evolved in lockstep.

:func:`run_chunk` is the only function the executors ship to a worker (a local
process or a Ray task). It is pure computation plus its own checkpoints: it
returns the result as a dict of arrays and the driver writes the chunk file,
so a Ray worker on another machine needs no shared disk for results (only to
resume from a checkpoint after a kill).

Checkpoints: every ``checkpoint_every`` generations the chunk writes its best
genome snapshots (``<key>.snap.npz``) and then the trainer's checkpoint
(``<key>.ckpt.npz``), both atomically. A restarted chunk loads the checkpoint
and keeps the snapshots up to its generation, so a kill loses at most one
checkpoint interval, and because every run depends only on its seed the
resumed chunk ends with exactly the numbers of an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evolution.loop import Reporter, run_generations

CHUNK_VERSION = 1
REPORT_EVERY_S = 0.5  # seconds between progress reports


@dataclass(frozen=True)
class ChunkTask:
    """What a worker needs to run one chunk.

    Attributes:
        key: unique name, e.g. ``2d_cp0.6_mp0.03/runs_000-009``.
        config: ``EvolveConfig.to_dict()`` of the configuration.
        run_index: index (within its configuration) of the chunk's first run.
        run_seeds: one seed per run.
        snapshot_every: generations between best-genome snapshots.
        snapshot_episodes: held-out episodes that pick a snapshot's best genome.
        checkpoint_every: generations between checkpoints (0: none).
        checkpoint_dir: where checkpoints go (``None``: no checkpoints).
        threads: numba threads for this worker (0: leave numba's default).
    """

    key: str
    config: dict[str, Any]
    run_index: int
    run_seeds: tuple[int, ...]
    snapshot_every: int
    snapshot_episodes: int = 5
    checkpoint_every: int = 500
    checkpoint_dir: str | None = None
    threads: int = 1

    @property
    def stem(self) -> str:
        """File stem of this chunk (the key with ``/`` turned into ``__``)."""
        return self.key.replace("/", "__")

    def checkpoint_paths(self) -> tuple[Path, Path] | None:
        """``(checkpoint, snapshots)`` paths, or None without a checkpoint folder."""
        if not self.checkpoint_dir:
            return None
        d = Path(self.checkpoint_dir)
        return d / f"{self.stem}.ckpt.npz", d / f"{self.stem}.snap.npz"


class _Snapshots(Reporter):
    """The best team every ``snapshot_every`` generations and at the end (behaviour-phase analysis)."""

    def __init__(self, task: ChunkTask, snaps: dict) -> None:
        self.every, self.episodes, self.snaps = max(1, int(task.snapshot_every)), \
            task.snapshot_episodes, snaps

    def _take(self, ev: Any) -> None:
        if ev.generation not in self.snaps:
            self.snaps[ev.generation] = ev.best_teams(ev.final_fitness(self.episodes))

    def start(self, ev: Any) -> None:  # noqa: D102
        if ev.generation % self.every == 0:
            self._take(ev)

    def generation(self, ev: Any, row: np.ndarray) -> None:  # noqa: D102
        if ev.generation % self.every == 0 and ev.generation < ev.config.generations:
            self._take(ev)

    def end(self, ev: Any) -> None:  # noqa: D102
        self._take(ev)


class _ChunkCheckpoint(Reporter):
    """Snapshots, then the trainer's checkpoint, atomically (not after the last generation:
    the driver writes the chunk file)."""

    def __init__(self, paths: tuple[Path, Path], stacked: Callable, wall: Callable, big_g: int
                 ) -> None:
        self.paths, self.stacked, self.wall, self.big_g = paths, stacked, wall, big_g

    def checkpoint(self, ev: Any) -> None:  # noqa: D102
        from pursuit_common.atomic import atomic_savez

        if ev.generation >= self.big_g:
            return
        gens, genomes, fit = self.stacked()
        atomic_savez(self.paths[1], generations=gens, genomes=genomes, fitness=fit,
                     wall_s=np.float64(self.wall()))
        ev.save_checkpoint(self.paths[0])


class _Progress(Reporter):
    """Run-generations done, reported at most every ``REPORT_EVERY_S`` seconds."""

    def __init__(self, progress: Callable[[int], None], n_runs: int, big_g: int) -> None:
        self.progress, self.n_runs, self.big_g = progress, n_runs, big_g
        self.pending, self.last = 0, time.perf_counter()

    def start(self, ev: Any) -> None:  # noqa: D102
        if ev.generation:
            self.progress(ev.generation * self.n_runs)

    def generation(self, ev: Any, row: np.ndarray) -> None:  # noqa: D102
        self.pending += self.n_runs
        if time.perf_counter() - self.last >= REPORT_EVERY_S or ev.generation == self.big_g:
            self.progress(self.pending)
            self.pending, self.last = 0, time.perf_counter()

    def end(self, ev: Any) -> None:  # noqa: D102
        if self.pending:
            self.progress(self.pending)
            self.pending = 0


def run_chunk(task: ChunkTask, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Evolve the chunk's runs to the end; return its result arrays.

    ``progress(n)`` is called now and then with the run-generations done since
    the last call (including those restored from a checkpoint).
    """
    if task.threads:
        import numba

        numba.set_num_threads(max(1, min(int(task.threads), numba.config.NUMBA_NUM_THREADS)))
    from evolution.trainer import Evolution, EvolveConfig

    cfg = EvolveConfig.from_dict(task.config)
    ev = Evolution(cfg, list(task.run_seeds))
    n_runs, big_g = len(task.run_seeds), cfg.generations
    snaps: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    spent = 0.0
    paths = task.checkpoint_paths()
    if paths and paths[0].exists():
        ev.load_checkpoint(paths[0])
        if paths[1].exists():
            with np.load(paths[1], allow_pickle=False) as z:
                spent = float(z["wall_s"])
                for i, g in enumerate(z["generations"].tolist()):
                    if g <= ev.generation:
                        snaps[int(g)] = (z["genomes"][:, i].copy(), z["fitness"][:, i].copy())
    elif paths:
        paths[0].parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def stacked() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        gens = sorted(snaps)
        return (np.array(gens, np.int64), np.stack([snaps[g][0] for g in gens], axis=1),
                np.stack([snaps[g][1] for g in gens], axis=1))

    reporters: list[Reporter] = [_Snapshots(task, snaps)]
    if paths and task.checkpoint_every:
        reporters.append(_ChunkCheckpoint(paths, stacked, lambda: spent + time.perf_counter() - t0,
                                          big_g))
    if progress:
        reporters.append(_Progress(progress, n_runs, big_g))
    run_generations(ev, big_g, reporters, task.checkpoint_every if paths else 0)
    final = ev.final_fitness()
    best, best_fit = ev.best_teams(final)
    gens, genomes, fit = stacked()
    bits = genomes.shape[-1]
    return {
        "version": np.int64(CHUNK_VERSION),
        "key": np.array(task.key),
        "config": np.array(json.dumps(cfg.to_dict(), sort_keys=True)),
        "run_index": np.arange(task.run_index, task.run_index + n_runs, dtype=np.int64),
        "run_seeds": np.array(task.run_seeds, np.int64),
        "metrics": ev.metrics.astype(np.float32),
        "genome_bits": np.int64(bits),
        "best_team": np.packbits(best, axis=-1),
        "best_fitness": best_fit.astype(np.float64),
        "snap_generations": gens,
        "snap_teams": np.packbits(genomes, axis=-1),
        "snap_fitness": fit.astype(np.float64),
        "wall_s": np.float64(spent + time.perf_counter() - t0),
        "pid": np.int64(os.getpid()),
    }


def unpack(packed: np.ndarray, bits: int) -> np.ndarray:
    """Inverse of the ``packbits`` in chunk files: 0/1 uint8 genomes of ``bits`` bits."""
    return np.unpackbits(packed, axis=-1, count=int(bits))
