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


def _team(ev: Any, fitness: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best team of every run and its held-out score: (R, T, L) genomes, (R,)."""
    pop = ev.state.population
    if ev.config.evaluation == "team":
        return pop.copy(), fitness.sum(axis=1)
    best = np.argmax(fitness, axis=1)
    rows = np.arange(pop.shape[0])
    return pop[rows, best][:, None].copy(), fitness[rows, best]


def run_chunk(task: ChunkTask, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Evolve the chunk's runs to the end; return its result arrays.

    ``progress(n)`` is called now and then with the run-generations done since
    the last call (including those restored from a checkpoint).
    """
    if task.threads:
        import numba

        numba.set_num_threads(max(1, min(int(task.threads), numba.config.NUMBA_NUM_THREADS)))
    from evolution.trainer import Evolution, EvolveConfig
    from pursuit_env.atomic import atomic_savez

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
    if progress and ev.generation:
        progress(ev.generation * n_runs)

    def snapshot() -> None:
        fit = ev.final_fitness(task.snapshot_episodes)
        snaps[ev.generation] = _team(ev, fit)

    def stacked() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        gens = sorted(snaps)
        return (np.array(gens, np.int64), np.stack([snaps[g][0] for g in gens], axis=1),
                np.stack([snaps[g][1] for g in gens], axis=1))

    every = max(1, int(task.snapshot_every))
    last_report, pending = time.perf_counter(), 0
    while ev.generation < big_g:
        if ev.generation % every == 0 and ev.generation not in snaps:
            snapshot()
        ev.step()
        pending += n_runs
        g = ev.generation
        if paths and task.checkpoint_every and g % task.checkpoint_every == 0 and g < big_g:
            gens, genomes, fit = stacked()
            atomic_savez(paths[1], generations=gens, genomes=genomes, fitness=fit,
                         wall_s=np.float64(spent + time.perf_counter() - t0))
            ev.save_checkpoint(paths[0])
        if progress and (time.perf_counter() - last_report >= REPORT_EVERY_S or g == big_g):
            progress(pending)
            pending, last_report = 0, time.perf_counter()
    if progress and pending:
        progress(pending)
    if big_g not in snaps:
        snapshot()
    final = ev.final_fitness()
    best, best_fit = _team(ev, final)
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
