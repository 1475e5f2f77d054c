"""Compiled kernels of the pursuit game: the single source of truth for the rules.

Everything here is a numba ``njit`` function over plain arrays. ``step_world``
and ``observe_world`` act on one world ``b`` of a batch; the batch functions loop
over worlds. The fused evolution kernel (``evolution.evaluate``) calls the same
per-world functions, so the GA, the RL baselines and the PettingZoo env all play
exactly one game.

The state keeps a (B, H, W) grid and (row, col) positions; the kernels index
each world's grid as one flat row of ``H * W`` cells (:func:`flat_grid`, a
view) and take every neighbour and sensor cell from a :class:`Geometry` of
lookup tables, so the hot loops do no wrap-around arithmetic.

Grid codes: ``EMPTY = 0``, ``PREDATOR = 1``, ``PREY = 2`` (bit 0 "predator",
bit 1 "prey": sensing reads them without a branch).
Directions, in the rules' order: left, right, up, down.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from pursuit_env._numba_cache import ensure_fresh

ensure_fresh()

EMPTY = np.int8(0)
PREDATOR = np.int8(1)
PREY = np.int8(2)

# (d_row, d_col) for left, right, up, down: the order of actions 1..4 and of the
# sensor bits.
DR = np.array([0, 0, -1, 1], dtype=np.int64)
DC = np.array([-1, 1, 0, 0], dtype=np.int64)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _mix(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def next_u64(rng: np.ndarray, b: int) -> np.uint64:
    """SplitMix64: advance world ``b``'s generator and return 64 random bits."""
    z = rng[b] + _GOLDEN
    rng[b] = z
    return _mix(z)


@njit(cache=True, inline="always")
def randint(rng: np.ndarray, b: int, n: int) -> int:
    """Uniform integer in ``[0, n)`` from world ``b``'s generator (n < 2**32)."""
    # Multiply-shift on the top 32 bits: unbiased enough (n << 2**32) and cheap.
    # np.int64, not int(): numba keeps int() of a uint64 unsigned, and unsigned
    # mixed with signed integers promotes to float64.
    return np.int64(((next_u64(rng, b) >> np.uint64(32)) * np.uint64(n)) >> np.uint64(32))


@njit(cache=True, inline="always")
def wrap(x, n):
    """``x mod n`` for ``-n <= x < 2 * n``: a step or a sensor ray off the edge.

    One compare-and-add each way instead of an integer division; it compiles
    to selects, not branches. Every caller adds an offset smaller than the side
    (``PursuitConfig`` keeps the sensor ranges below half of it).
    """
    x = x + n if x < 0 else x
    return x - n if x >= n else x


@njit(cache=True)
def seed_worlds(seed: int, n_worlds: int, offset: int) -> np.ndarray:
    """Generator states for worlds ``offset .. offset + n_worlds - 1`` of ``seed``.

    World ``b``'s state depends only on ``(seed, b)``, never on the batch size,
    so world 0 of a batch and a single-world env with the same seed agree.
    """
    out = np.empty(n_worlds, dtype=np.uint64)
    s = _mix(np.uint64(seed) + _GOLDEN)
    for i in range(n_worlds):
        out[i] = _mix(s ^ _mix(np.uint64(offset + i) * _GOLDEN + _M2))
    return out


class Geometry(NamedTuple):
    """Lookup tables of one grid shape and sensor ranges (see :func:`geometry`).

    Cells are numbered ``row * W + col``; the kernels index a world's grid as a
    flat ``(H * W,)`` row. Tables replace the wrap-around arithmetic of every
    neighbour and sensor cell in the hot loops.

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
def _rays(h, w, reach):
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
def cell_of(pos, b, i, width) -> int:
    """The flat cell of agent ``i`` of world ``b`` in a (B, K, 2) position array."""
    return pos[b, i, 0] * width + pos[b, i, 1]


@njit(cache=True)
def place_world(b, g, pred, prey, rng, cells, geo):
    """Put world ``b``'s agents on distinct uniformly random cells.

    ``g`` is the flat (B, H*W) grid, ``cells`` a scratch array of length
    ``H * W``. Predators take the first draws of a partial Fisher-Yates
    shuffle, prey the next ones.
    """
    hw = g.shape[1]
    n, m = pred.shape[1], prey.shape[1]
    for i in range(hw):
        cells[i] = i
    g[b, :] = EMPTY
    for i in range(n + m):
        j = i + randint(rng, b, hw - i)
        tmp = cells[i]
        cells[i] = cells[j]
        cells[j] = tmp
        x = cells[i]
        if i < n:
            pred[b, i, 0] = geo.rc[x, 0]
            pred[b, i, 1] = geo.rc[x, 1]
            g[b, x] = PREDATOR
        else:
            prey[b, i - n, 0] = geo.rc[x, 0]
            prey[b, i - n, 1] = geo.rc[x, 1]
            g[b, x] = PREY


@njit(cache=True, inline="always")
def is_encircled(g, b, x, nbr) -> bool:
    """All four neighbours of flat cell ``x`` hold predators."""
    for d in range(4):
        if g[b, nbr[x, d]] != PREDATOR:
            return False
    return True


@njit(cache=True)
def update_encircled(b, g, prey, encircled, geo):
    """Recompute ``encircled[b, :]`` from the grid; return how many are encircled."""
    k = 0
    for m in range(prey.shape[1]):
        e = is_encircled(g, b, cell_of(prey, b, m, geo.width), geo.nbr)
        encircled[b, m] = e
        k += e
    return k


@njit(cache=True, inline="always")
def sense_bits(g, b, x, ray, out, i, dup):
    """Write the ``8 * R`` sensor bits of a robot on flat cell ``x`` into ``out[b, i]``.

    ``out`` is the (B, N, D) observation array. Bits ``d * R + k - 1`` are
    predators at distance ``k`` in direction ``d``; bits ``4R + d * R + k - 1``
    the same for prey. With ``dup`` the block is copied right after itself (the
    paper's 32 inputs). Indexes ``out`` directly: a per-robot array view costs
    a reference count update each.
    """
    nr = ray.shape[1]
    for j in range(nr):
        v = g[b, ray[x, j]]
        # Cell codes 0 / 1 / 2: bit 0 is "predator", bit 1 is "prey".
        out[b, i, j] = v & 1
        out[b, i, j + nr] = v >> 1
    if dup:
        for j in range(2 * nr):
            out[b, i, 2 * nr + j] = out[b, i, j]


@njit(cache=True, inline="always")
def sense_code(g, b, x, ray) -> int:
    """The ``8 * R`` sensor bits of a robot on flat cell ``x`` packed into an int.

    Bit ``i`` of the result is sensor bit ``i`` of :func:`sense_bits`.
    """
    nr = ray.shape[1]
    code = 0
    for j in range(nr):
        # Branch-free: the cells a robot sees are unpredictable.
        v = np.int64(g[b, ray[x, j]])
        code |= ((v & 1) << j) | ((v >> 1) << (nr + j))
    return code


@njit(cache=True, inline="always")
def observe_world(b, g, pred, geo, dup, out):
    """Observations of world ``b``'s predators into ``out[b]`` (N, D)."""
    for i in range(pred.shape[1]):
        sense_bits(g, b, cell_of(pred, b, i, geo.width), geo.ray, out, i, dup)


@njit(cache=True, parallel=True)
def observe_batch(g, pred, geo, dup, out):
    """Observations of every predator of every world into ``out`` (B, N, D)."""
    for b in prange(pred.shape[0]):
        observe_world(b, g, pred, geo, dup, out)


@njit(cache=True)
def observe_batch_serial(g, pred, geo, dup, out):
    """:func:`observe_batch` on one thread (small batches: no thread start-up)."""
    for b in range(pred.shape[0]):
        observe_world(b, g, pred, geo, dup, out)


@njit(cache=True, inline="always")
def _torus_dist(r1, c1, r2, c2, h, w) -> int:
    dr = abs(r1 - r2)
    dc = abs(c1 - c2)
    return min(dr, h - dr) + min(dc, w - dc)


@njit(cache=True, inline="always")
def move_prey(b, g, prey, geo, seen, rng, random_ties):
    """Each prey of world ``b`` flees, in index order (RULES.md, Prey policy).

    ``seen`` is a scratch ``(4 * prey_range,)`` array. Ties between equally
    good candidates go by the priority left > right > up > down > stay, or,
    with ``random_ties`` (the option ``prey_ties="random"``), uniformly.
    """
    w = geo.width
    h = g.shape[1] // w
    nbr, rc = geo.nbr, geo.rc
    for m in range(prey.shape[1]):
        x = cell_of(prey, b, m, w)
        n_seen = 0
        for j in range(geo.prey_ray.shape[1]):
            y = geo.prey_ray[x, j]
            if g[b, y] == PREDATOR:
                seen[n_seen] = y
                n_seen += 1
        # Candidates in priority order left, right, up, down, stay; strict '>'
        # keeps the earliest of tied candidates.
        best_d = 4
        best_score = -1
        n_best = 0
        for d in range(5):
            if d < 4:
                y = nbr[x, d]
                if g[b, y] != EMPTY:
                    continue
            else:
                y = x
            score = 0
            for s in range(n_seen):
                score += _torus_dist(rc[y, 0], rc[y, 1], rc[seen[s], 0], rc[seen[s], 1], h, w)
            if score > best_score:
                best_score = score
                best_d = d
                n_best = 1
            elif score == best_score and random_ties:
                # Reservoir sampling: uniform among the tied candidates.
                n_best += 1
                if randint(rng, b, n_best) == 0:
                    best_d = d
        if best_d < 4:
            y = nbr[x, best_d]
            g[b, x] = EMPTY
            g[b, y] = PREY
            prey[b, m, 0] = rc[y, 0]
            prey[b, m, 1] = rc[y, 1]


@njit(cache=True, inline="always")
def move_predators(b, g, pred, actions, rng, random_order, order, geo):
    """Apply world ``b``'s predator moves one at a time; blocked moves stay.

    ``order`` is a scratch int array of length N. With ``random_order`` a fresh
    uniform permutation is drawn from the world's generator every step.
    """
    n = pred.shape[1]
    for i in range(n):
        order[i] = i
    if random_order:
        for i in range(n - 1, 0, -1):
            j = randint(rng, b, i + 1)
            tmp = order[i]
            order[i] = order[j]
            order[j] = tmp
    for s in range(n):
        i = order[s]
        x = cell_of(pred, b, i, geo.width)
        y = geo.target[x, actions[i]]
        # EAT aims at the robot's own, non-empty cell, so it stays like any
        # blocked move. (LLVM compiles this select to a branch; arithmetic
        # forms of it compile to the same branch.)
        z = y if g[b, y] == EMPTY else x
        g[b, x] = EMPTY
        g[b, z] = PREDATOR
        pred[b, i, 0] = geo.rc[z, 0]
        pred[b, i, 1] = geo.rc[z, 1]


@njit(cache=True, inline="always")
def score_world(b, g, pred, prey, actions, encircled, w_adj, w_eat, rewards, adjacent, geo):
    """Rewards of world ``b`` after the moves: ``f1 * w_adj + f2 * w_eat``.

    Fills ``rewards[b]`` and ``adjacent[b]``; returns the team's sum.
    """
    w = geo.width
    h = g.shape[1] // w
    total = 0.0
    for i in range(pred.shape[1]):
        r, c = pred[b, i, 0], pred[b, i, 1]
        adj = False
        eat = False
        for m in range(prey.shape[1]):
            if _torus_dist(r, c, prey[b, m, 0], prey[b, m, 1], h, w) == 1:
                adj = True
                if encircled[b, m] and actions[i] == 0:
                    eat = True
        rew = (w_adj if adj else 0.0) + (w_eat if eat else 0.0)
        rewards[b, i] = rew
        adjacent[b, i] = adj
        total += rew
    return total


@njit(cache=True, inline="always")
def step_world(
    b, actions, g, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, geo,
    w_adj, w_eat, order, seen, prey_random,
):
    """One full step of world ``b`` (RULES.md, One step); updates the metrics.

    ``g`` is the flat (B, H*W) grid, ``geo`` the :class:`Geometry` of the game.
    Returns the number of prey encircled after the step.
    """
    move_predators(b, g, pred, actions, rng, random_order, order, geo)
    move_prey(b, g, prey, geo, seen, rng, prey_random)
    t[b] += 1
    n_enc = 0
    new_events = 0
    for m in range(prey.shape[1]):
        was = encircled[b, m]
        e = is_encircled(g, b, cell_of(prey, b, m, geo.width), geo.nbr)
        encircled[b, m] = e
        n_enc += e
        if e and not was:
            new_events += 1
    team_reward[b] += score_world(
        b, g, pred, prey, actions, encircled, w_adj, w_eat, rewards, adjacent, geo
    )
    if n_enc > 0:
        captured_steps[b] += 1
        if first_capture[b] < 0:
            first_capture[b] = t[b]
    capture_events[b] += new_events
    return n_enc


# No NRT: without the runtime numba emits no atomic reference counting for the
# arrays the inlined step takes, which otherwise costs a large part of a step.
@njit(cache=True, _nrt=False)
def _step_worlds(
    lo, hi, actions, g, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, geo, w_adj, w_eat,
    prey_random, order, seen, n_enc,
):
    for b in range(lo, hi):
        n_enc[b] = step_world(
            b, actions[b], g, pred, prey, rng, t, encircled, team_reward,
            captured_steps, capture_events, first_capture, rewards, adjacent,
            random_order, geo, w_adj, w_eat, order, seen, prey_random,
        )


# Worlds per block of the parallel step (each block has its own scratch).
STEP_BLOCK = 16


@njit(cache=True, parallel=True)
def step_batch(
    actions, g, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, geo,
    w_adj, w_eat, prey_random,
):
    """Step every world of the batch; ``actions`` is (B, N). Returns n encircled (B,)."""
    n_worlds, n = pred.shape[0], pred.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    # Worlds are independent (each has its own generator), so the parallel loop
    # gives the same result on any number of threads.
    for k in prange((n_worlds + STEP_BLOCK - 1) // STEP_BLOCK):
        order = np.empty(n, dtype=np.int64)
        seen = np.empty(geo.prey_ray.shape[1], dtype=np.int64)
        _step_worlds(
            k * STEP_BLOCK, min(n_worlds, (k + 1) * STEP_BLOCK), actions, g, pred, prey, rng, t,
            encircled, team_reward, captured_steps, capture_events, first_capture, rewards,
            adjacent, random_order, geo, w_adj, w_eat, prey_random, order, seen, n_enc,
        )
    return n_enc


@njit(cache=True)
def step_batch_serial(
    actions, g, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, geo,
    w_adj, w_eat, prey_random,
):
    """:func:`step_batch` on one thread (small batches: no thread start-up)."""
    n_worlds, n = pred.shape[0], pred.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    seen = np.empty(geo.prey_ray.shape[1], dtype=np.int64)
    _step_worlds(
        0, n_worlds, actions, g, pred, prey, rng, t, encircled, team_reward, captured_steps,
        capture_events, first_capture, rewards, adjacent, random_order, geo, w_adj, w_eat,
        prey_random, order, seen, n_enc,
    )
    return n_enc


@njit(cache=True)
def place_batch(mask, g, pred, prey, rng, t, encircled, geo):
    """Randomly re-place every world ``b`` with ``mask[b]``; reset its clock."""
    cells = np.empty(g.shape[1], dtype=np.int64)
    for b in range(pred.shape[0]):
        if mask[b]:
            place_world(b, g, pred, prey, rng, cells, geo)
            t[b] = 0
            update_encircled(b, g, prey, encircled, geo)
