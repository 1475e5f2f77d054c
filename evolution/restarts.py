"""Restarts: R independent runs of one configuration, the best team over all of them.

``EvolveConfig.restarts = R`` makes :func:`evolution.run.evolve` evolve R runs
of the same configuration in lockstep (one :class:`~evolution.trainer.Evolution`
with R run seeds; the compiled kernels spread the runs over the cores). Restart
0 uses the configuration's ``seed`` itself, so ``restarts=1`` is exactly the
single run; restart ``r > 0`` uses a seed derived from ``(seed, r)`` on a stream
of its own. At the end every restart's best team is scored on the held-out
episodes of ``final_fitness`` and the best of them (ties to the lowest restart)
is the run's team.
"""

from __future__ import annotations

import numpy as np

from evolution.bounds import MAX_EVOLVE_SEED
from evolution.trainer import derived_seed

#: Stream offset of the restart seeds (apart from the trainer's GA and final streams).
RESTART_STREAM = 1 << 42


def restart_seeds(seed: int, restarts: int) -> list[int]:
    """The run seed of every restart: ``[seed, s_1, ..., s_{R-1}]``, each in ``0..MAX_EVOLVE_SEED``."""
    return [int(seed)] + [derived_seed(int(seed), RESTART_STREAM + r) % MAX_EVOLVE_SEED
                          for r in range(1, int(restarts))]


def pick(scores: np.ndarray) -> int:
    """The restart whose best team scores highest on the held-out episodes (ties: the lowest)."""
    return int(np.argmax(np.asarray(scores, np.float64)))


def summary(seeds: list[int], scores: np.ndarray, picked: int) -> dict:
    """``summary.json``'s ``restarts`` entry: the pick and every restart's seed and held-out fitness."""
    return {"count": len(seeds), "picked": int(picked), "seeds": [int(s) for s in seeds],
            "final_fitness": [float(v) for v in np.asarray(scores, np.float64)]}
