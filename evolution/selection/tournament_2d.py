"""2-D-area selection: the population sits on a small 2-D torus.

P slots form a ``rows x cols`` torus (the most square factorisation with
``rows >= cols``: 5 x 4 for 20; slot = row * cols + col). A tournament takes a
4 x 4 window anchored at a random cell and cuts it into four 2 x 2 blocks, in a
checkerboard: the diagonal blocks give the parents, the other two the losers,
so every loser block shares an edge with both parent blocks::

    col:     c  c+1 c+2 c+3
    row r    P1 P1  L1  L1
    row r+1  P1 P1  L1  L1
    row r+2  L2 L2  P2  P2
    row r+3  L2 L2  P2  P2
"""

from __future__ import annotations

import numpy as np
from numba import njit

from evolution.selection.base import GAState, register
from evolution.selection.tournament import Tournament
from pursuit_env import rng as PK


def torus_shape(p: int) -> tuple[int, int]:
    """``(rows, cols)`` with ``rows * cols == p``, ``rows >= cols``, most square."""
    best = (p, 1)
    for c in range(1, int(p**0.5) + 1):
        if p % c == 0:
            best = (p // c, c)
    return best


# (block row, block col) of groups P1, P2, L1, L2.
BLOCKS = np.array([[0, 0], [1, 1], [0, 1], [1, 0]], np.int64)


@njit(cache=True)
def _draw(rng, rows, cols, out):  # noqa: ANN001, ANN202
    for r in range(out.shape[0]):
        r0 = PK.randint(rng, r, rows)
        c0 = PK.randint(rng, r, cols)
        for g in range(4):
            k = 0
            for i in range(2):
                for j in range(2):
                    rr = (r0 + 2 * BLOCKS[g, 0] + i) % rows
                    cc = (c0 + 2 * BLOCKS[g, 1] + j) % cols
                    out[r, g, k] = rr * cols + cc
                    k += 1


@register("tournament-2d")
class AreaTournament(Tournament):
    """Groups are the four 2 x 2 blocks of a 4 x 4 window on the population torus."""

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        rows, cols = torus_shape(population)
        if rows < 4 or cols < 4:
            raise ValueError(
                f"tournament-2d needs a population that forms a torus of at least 4 x 4 "
                f"(e.g. 16, 20, 24, 25), got {population} = {rows} x {cols}")
        super().__init__(population, operators, network)
        self.shape = (rows, cols)

    def groups(self, state: GAState) -> np.ndarray:
        """(R, 4, 4): blocks P1, P2 (parents), L1, L2 (losers)."""
        out = np.empty((state.population.shape[0], 4, 4), np.int64)
        _draw(state.rng, self.shape[0], self.shape[1], out)
        return out
