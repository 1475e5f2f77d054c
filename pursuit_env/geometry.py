"""The torus: cell codes, directions and the lookup tables every kernel reads.

A world's grid is indexed as one flat row of ``H * W`` cells, cell
``row * W + col``; every neighbour and sensor cell comes from a
:class:`Geometry` of lookup tables, so the hot loops do no wrap-around
arithmetic.

Grid codes: ``EMPTY = 0``, ``PREDATOR = 1``, ``PREY = 2`` (bit 0 "predator",
bit 1 "prey": sensing reads them without a branch). Directions, in the rules'
order (and the order of actions 1..4 and of the sensor bits): left, right,
up, down.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

EMPTY = np.int8(0)
PREDATOR = np.int8(1)
PREY = np.int8(2)

# (d_row, d_col) for left, right, up, down.
DR = np.array([0, 0, -1, 1], dtype=np.int64)
DC = np.array([-1, 1, 0, 0], dtype=np.int64)


@njit(cache=True, inline="always")
def wrap(x: int, n: int) -> int:
    """``x`` modulo ``n`` for ``-n <= x < 2n``, without a division.

    Every caller adds an offset smaller than the side (``PursuitConfig``
    keeps the sensor ranges below half of it).
    """
    x = x + n if x < 0 else x
    return x - n if x >= n else x


class Geometry(NamedTuple):
    """Lookup tables of one grid shape and sensor ranges (see :func:`geometry`).

    Attributes:
        nbr: (H*W, 4) the neighbour of each cell to the left, right, up, down.
        target: (H*W, 5) the cell each action 0..4 aims at: the cell itself for
            EAT, then the four neighbours.
        ray: (H*W, 4R) the cells a predator senses, in sensor-bit order: entry
            ``d * R + k - 1`` is ``k`` cells away in direction ``d``.
        prey_ray: (H*W, 4Rp) the same for the prey's sensor range.
        rc: (H*W, 2) each cell's ``(row, col)``.
        width: W.
    """

    nbr: np.ndarray
    target: np.ndarray
    ray: np.ndarray
    prey_ray: np.ndarray
    rc: np.ndarray
    width: int


@njit(cache=True)
def _rays(h, w, reach):  # noqa: ANN001, ANN202
    out = np.empty((h * w, 4 * reach), np.int64)
    for r in range(h):
        for c in range(w):
            for d in range(4):
                rr, cc = r, c
                for k in range(reach):
                    rr = wrap(rr + DR[d], h)
                    cc = wrap(cc + DC[d], w)
                    out[r * w + c, d * reach + k] = rr * w + cc
    return out


def geometry(shape: tuple[int, int], sensor_range: int, prey_range: int) -> Geometry:
    """The :class:`Geometry` tables of an ``(H, W)`` torus and the two sensor ranges."""
    h, w = int(shape[0]), int(shape[1])
    cells = np.arange(h * w, dtype=np.int64)
    rc = np.stack([cells // w, cells % w], axis=1)
    nbr = _rays(h, w, 1)
    return Geometry(
        nbr=nbr, target=np.ascontiguousarray(np.concatenate([cells[:, None], nbr], axis=1)),
        ray=_rays(h, w, int(sensor_range)),
        prey_ray=_rays(h, w, int(prey_range)), rc=np.ascontiguousarray(rc), width=w,
    )


def flat_grid(grid: np.ndarray) -> np.ndarray:
    """A ``(B, H * W)`` view of a ``(B, H, W)`` grid (never a copy: the kernels write to it)."""
    if grid.ndim != 3 or not grid.flags.c_contiguous:
        raise ValueError(f"grid must be a C-contiguous (B, H, W) array, got shape {grid.shape}")
    return grid.reshape(grid.shape[0], grid.shape[1] * grid.shape[2])


@njit(cache=True, inline="always")
def cell_of(pos: np.ndarray, b: int, i: int, width: int) -> int:
    """The flat cell of agent ``i`` of world ``b`` in a (B, K, 2) position array."""
    return pos[b, i, 0] * width + pos[b, i, 1]


@njit(cache=True, inline="always")
def torus_dist(r1: int, c1: int, r2: int, c2: int, h: int, w: int) -> int:
    """Toroidal Manhattan distance between ``(r1, c1)`` and ``(r2, c2)``."""
    dr = abs(r1 - r2)
    dc = abs(c1 - c2)
    return min(dr, h - dr) + min(dc, w - dc)
