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

# The restart seeds are derived beside the trainer's other seed streams.
from evolution.trainer import RESTART_STREAM, restart_seeds

__all__ = ["RESTART_STREAM", "pick", "restart_seeds", "summary"]


def pick(scores: np.ndarray) -> int:
    """The restart whose best team scores highest on the held-out episodes (ties: the lowest)."""
    return int(np.argmax(np.asarray(scores, np.float64)))


def summary(seeds: list[int], scores: np.ndarray, picked: int) -> dict:
    """``summary.json``'s ``restarts`` entry: the pick and every restart's seed and held-out fitness."""
    return {"count": len(seeds), "picked": int(picked), "seeds": [int(s) for s in seeds],
            "final_fitness": [float(v) for v in np.asarray(scores, np.float64)]}
