# ruff: noqa: ANN001
"""numba kernels of the scripted teams (see :mod:`baselines.scripted`).

Directions, as in the core: 0 left, 1 right, 2 up, 3 down; actions 0 EAT,
1..4 the moves in that order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

# The core's direction tables, torus distance and SplitMix64 mixer: one definition of each.
from pursuit_env.geometry import DC as _DC
from pursuit_env.geometry import DR as _DR
from pursuit_env.geometry import torus_dist
from pursuit_env.rng import GOLDEN as _GOLDEN
from pursuit_env.rng import M2 as _M2
from pursuit_env.rng import mix as _mix

EAT, LEFT, RIGHT, UP, DOWN = 0, 1, 2, 3, 4


# -- randomness ----------------------------------------------------------------
@njit(cache=True, inline="always")
def _rand_action(key: np.uint64, t: int, i: int) -> int:
    """A uniform action 0..4 from a world key, a step and a predator index."""
    z = _mix(key ^ _mix(np.uint64(t) * _GOLDEN + np.uint64(i) * _M2 + np.uint64(1)))
    return int(((z >> np.uint64(32)) * np.uint64(5)) >> np.uint64(32))


@njit(cache=True, inline="always")
def _rand_move(key: np.uint64, t: int, i: int) -> int:
    """A uniform move 1..4 (never EAT) from a world key, a step and a predator index."""
    z = _mix(key ^ _mix(np.uint64(t) * _GOLDEN + np.uint64(i) * _M2 + np.uint64(2)))
    return 1 + int(((z >> np.uint64(32)) * np.uint64(4)) >> np.uint64(32))


@njit(cache=True)
def _world_keys(seed_key, rng, out):
    for b in range(rng.shape[0]):
        out[b] = _mix(seed_key ^ _mix(rng[b]))


# -- kernels ---------------------------------------------------------------------
@njit(cache=True, parallel=True)
def _random_kernel(keys, t, out):
    for b in prange(out.shape[0]):
        for i in range(out.shape[1]):
            out[b, i] = _rand_action(keys[b], t[b], i)


@njit(cache=True, inline="always")
def _greedy_one(obs, b, i, prey_bit, key, t):
    """Greedy action of predator ``i`` of world ``b`` from its sensor bits.

    ``prey_bit[d, k - 1]`` is the observation index of "prey ``k`` away in
    direction ``d``" (``pursuit_env.kernels.sensor_index``).
    """
    for k in range(prey_bit.shape[1]):  # nearest sighting first, then direction order
        for d in range(4):
            if obs[b, i, prey_bit[d, k]] > 0.5:
                return EAT if k == 0 else d + 1
    return _rand_move(key, t, i)


@njit(cache=True, parallel=True)
def _greedy_kernel(obs, prey_bit, keys, t, out):
    for b in prange(out.shape[0]):
        for i in range(out.shape[1]):
            out[b, i] = _greedy_one(obs, b, i, prey_bit, keys[b], t[b])


@njit(cache=True, inline="always")
def _signed(delta, size):
    """Shortest signed torus offset (ties: positive)."""
    d = delta % size
    if 2 * d > size:
        d -= size
    return d


class Positions(NamedTuple):
    """Where the robots stand, the kernels' bundle: (B, N, 2) predators, (B, M, 2) prey,
    the torus' sides."""

    pred: np.ndarray
    prey: np.ndarray
    h: int
    w: int


class Rule(NamedTuple):
    """The distributed team's variant: the rule for a predator without a position
    (0 greedy, 1 stay, 2 random) and the choosing order (nearest predator first)."""

    unassigned: int
    nearest_first: bool


@njit(cache=True)
def _assign_world(b, pos, target, rank, order, dist, taken, nearest_first):
    """The Fig. 1 protocol in world ``b``; fills ``target[b]`` and ``rank[b]``.

    ``target[b, i]`` is the capture position of predator ``i`` as a direction
    0..3 (left, right, up, down of its prey) or -1, and ``rank[b, i]`` the
    order in which it chose (0 = first), -1 if it got none. Each predator
    belongs to its nearest prey (ties: lower prey index).
    """
    pred, prey, h, w = pos.pred, pos.prey, pos.h, pos.w
    n, m = pred.shape[1], prey.shape[1]
    for i in range(n):
        target[b, i] = -1
        rank[b, i] = -1
    if m == 0:
        return
    owner = np.empty(n, np.int64)
    for i in range(n):
        best = 1 << 60
        for j in range(m):
            dd = torus_dist(pred[b, i, 0], pred[b, i, 1], prey[b, j, 0], prey[b, j, 1], h, w)
            if dd < best:
                best = dd
                owner[i] = j
        dist[i] = best
    for j in range(m):
        # Predators of prey j, farthest first; ties go to the lower index.
        k = 0
        for i in range(n):
            if owner[i] == j:
                order[k] = i
                k += 1
        for a in range(1, k):  # stable insertion sort by distance, descending
            x = order[a]
            c = a - 1
            while c >= 0 and (dist[order[c]] > dist[x] if nearest_first else dist[order[c]] < dist[x]):
                order[c + 1] = order[c]
                c -= 1
            order[c + 1] = x
        for d in range(4):
            taken[d] = False
        pr, pc = prey[b, j, 0], prey[b, j, 1]
        for s in range(min(k, 4)):
            i = order[s]
            best = 1 << 60
            best_d = -1
            for d in range(4):  # closest free position; ties: left, right, up, down
                if taken[d]:
                    continue
                tr, tc = (pr + _DR[d]) % h, (pc + _DC[d]) % w
                dd = torus_dist(pred[b, i, 0], pred[b, i, 1], tr, tc, h, w)
                if dd < best:
                    best = dd
                    best_d = d
            taken[best_d] = True
            target[b, i] = j * 4 + best_d
            rank[b, i] = s


@njit(cache=True, parallel=True)
def _assign_kernel(pos, target, rank, nearest_first):
    n = pos.pred.shape[1]
    for b in prange(pos.pred.shape[0]):
        order = np.empty(n, np.int64)
        dist = np.empty(n, np.int64)
        taken = np.empty(4, np.bool_)
        _assign_world(b, pos, target, rank, order, dist, taken, nearest_first)


@njit(cache=True, inline="always")
def _step_toward(grid, b, r, c, tr, tc, h, w):
    """A move that shortens the torus distance to ``(tr, tc)`` onto a free cell.

    The axis with the larger gap goes first; if its cell is occupied the other
    shortening move is tried; if both are blocked the predator waits (EAT).
    """
    dr = _signed(tr - r, h)
    dc = _signed(tc - c, w)
    if dr == 0 and dc == 0:
        return EAT
    mv = np.empty(2, np.int64)
    nm = 0
    vert = (UP if dr < 0 else DOWN) if dr != 0 else -1
    horz = (LEFT if dc < 0 else RIGHT) if dc != 0 else -1
    if abs(dr) > abs(dc):
        first, second = vert, horz
    else:
        first, second = horz, vert
    mv[0] = first
    nm = 1
    if second >= 0:
        mv[1] = second
        nm = 2
    for s in range(nm):
        a = mv[s]
        if grid[b, (r + _DR[a - 1]) % h, (c + _DC[a - 1]) % w] == 0:
            return a
    return EAT


@njit(cache=True, parallel=True)
def _distributed_kernel(obs, prey_bit, grid, pos, keys, t, rule, out):
    pred, prey, h, w = pos.pred, pos.prey, pos.h, pos.w
    unassigned, nearest_first = rule.unassigned, rule.nearest_first
    n_worlds, n = pred.shape[0], pred.shape[1]
    target = np.empty((n_worlds, n), np.int64)
    rank = np.empty((n_worlds, n), np.int64)
    for b in prange(n_worlds):
        order = np.empty(n, np.int64)
        dist = np.empty(n, np.int64)
        taken = np.empty(4, np.bool_)
        _assign_world(b, pos, target, rank, order, dist, taken, nearest_first)
        for i in range(n):
            tg = target[b, i]
            if tg >= 0:
                j, d = tg // 4, tg % 4
                tr = (prey[b, j, 0] + _DR[d]) % h
                tc = (prey[b, j, 1] + _DC[d]) % w
                out[b, i] = _step_toward(grid, b, pred[b, i, 0], pred[b, i, 1], tr, tc, h, w)
            elif unassigned == 0:
                out[b, i] = _greedy_one(obs, b, i, prey_bit, keys[b], t[b])
            elif unassigned == 1:
                out[b, i] = EAT
            else:
                out[b, i] = _rand_action(keys[b], t[b], i)
