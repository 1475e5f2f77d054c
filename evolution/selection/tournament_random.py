"""Random selection: the 16 tournament members are drawn uniformly, without
replacement, from the whole population; groups are consecutive fours of the draw.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from evolution.selection import operators as K
from evolution.selection.base import GAState, register
from evolution.selection.tournament import Tournament


@njit(cache=True)
def _draw(rng, p, out):  # noqa: ANN001, ANN202
    for r in range(out.shape[0]):
        K.draw_distinct(rng, r, p, 16, out[r])


@register("tournament-random")
class RandomTournament(Tournament):
    """Four groups of four drawn uniformly from the population."""

    def groups(self, state: GAState) -> np.ndarray:
        """(R, 4, 4) uniformly drawn distinct slots."""
        out = np.empty((state.population.shape[0], 16), np.int64)
        _draw(state.rng, self.population, out)
        return out.reshape(-1, 4, 4)
