"""Linear-area selection: the population sits on a ring of P slots.

A tournament takes a window of 16 consecutive slots starting at a random slot
``s`` and cuts it into four runs of four, A B C D in ring order. A and C give
the parents, B and D the losers, so each child lands right next to a parent's
run (a cellular GA on a ring)::

    ring:  ... | s .. s+3 | s+4 .. s+7 | s+8 .. s+11 | s+12 .. s+15 | ...
                 A parent    B loser      C parent      D loser
"""

from __future__ import annotations

import numpy as np
from numba import njit

from evolution.selection.base import GAState, register
from evolution.selection.tournament import Tournament
from pursuit_env import rng as PK

ROLE_ORDER = (0, 2, 1, 3)  # runs A, C are parents; B, D losers


@njit(cache=True)
def _draw(rng, p, out):  # noqa: ANN001, ANN202
    for r in range(out.shape[0]):
        s = PK.randint(rng, r, p)
        for j in range(16):
            out[r, j] = (s + j) % p


@register("tournament-linear")
class LinearTournament(Tournament):
    """Groups are consecutive runs of a 16-slot window on a ring."""

    def groups(self, state: GAState) -> np.ndarray:
        """(R, 4, 4): runs A, C (parents) then B, D (losers)."""
        out = np.empty((state.population.shape[0], 16), np.int64)
        _draw(state.rng, self.population, out)
        return out.reshape(-1, 4, 4)[:, ROLE_ORDER]
