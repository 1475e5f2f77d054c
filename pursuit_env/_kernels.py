"""Compiled kernels of the pursuit game: the single source of truth for the rules.

Everything here is a numba ``njit`` function over plain arrays. ``step_world``
and ``observe_world`` act on one world ``b`` of a batch; the batch functions loop
over worlds. The fused evolution kernel (``evolution.evaluate``) calls the same
per-world functions, so the GA, the RL baselines and the PettingZoo env all play
exactly one game.

Grid codes: ``EMPTY = 0``, ``PREDATOR = 1``, ``PREY = 2``.
Directions, in the rules' order: left, right, up, down.
"""

from __future__ import annotations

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
    """``x mod n`` for the small offsets used here (a step or a sensor ray).

    A compare-and-add instead of an integer division: the hot loops wrap
    coordinates that are off by less than ``n`` (any ``x`` is still handled).
    """
    while x < 0:
        x += n
    while x >= n:
        x -= n
    return x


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


@njit(cache=True)
def place_world(b, grid, pred, prey, rng, cells):
    """Put world ``b``'s agents on distinct uniformly random cells.

    ``cells`` is a scratch array of length ``H * W``. Predators take the first
    draws of a partial Fisher-Yates shuffle, prey the next ones.
    """
    h, w = grid.shape[1], grid.shape[2]
    n, m = pred.shape[1], prey.shape[1]
    for i in range(h * w):
        cells[i] = i
    grid[b, :, :] = EMPTY
    for i in range(n + m):
        j = i + randint(rng, b, h * w - i)
        tmp = cells[i]
        cells[i] = cells[j]
        cells[j] = tmp
        r, c = cells[i] // w, cells[i] % w
        if i < n:
            pred[b, i, 0] = r
            pred[b, i, 1] = c
            grid[b, r, c] = PREDATOR
        else:
            prey[b, i - n, 0] = r
            prey[b, i - n, 1] = c
            grid[b, r, c] = PREY


@njit(cache=True, inline="always")
def is_encircled(grid, b, r, c) -> bool:
    """All four neighbours of cell ``(r, c)`` hold predators."""
    h, w = grid.shape[1], grid.shape[2]
    for d in range(4):
        if grid[b, wrap(r + DR[d], h), wrap(c + DC[d], w)] != PREDATOR:
            return False
    return True


@njit(cache=True)
def update_encircled(b, grid, prey, encircled):
    """Recompute ``encircled[b, :]`` from the grid; return how many are encircled."""
    k = 0
    for m in range(prey.shape[1]):
        e = is_encircled(grid, b, prey[b, m, 0], prey[b, m, 1])
        encircled[b, m] = e
        k += e
    return k


@njit(cache=True, inline="always")
def sense_bits(grid, b, r, c, rng_range, out, i, dup):
    """Write the ``8 * R`` sensor bits of a robot at ``(r, c)`` into ``out[b, i]``.

    ``out`` is the (B, N, D) observation array. Bits ``d * R + k - 1`` are
    predators at distance ``k`` in direction ``d``; bits ``4R + d * R + k - 1``
    the same for prey. With ``dup`` the block is copied right after itself (the
    paper's 32 inputs). Indexes ``out`` directly: a per-robot array view costs
    a reference count update each.
    """
    h, w = grid.shape[1], grid.shape[2]
    nb = 8 * rng_range
    for d in range(4):
        dr, dc = DR[d], DC[d]
        rr, cc = r, c
        for k in range(rng_range):
            rr = wrap(rr + dr, h)
            cc = wrap(cc + dc, w)
            cell = grid[b, rr, cc]
            j = d * rng_range + k
            out[b, i, j] = 1.0 if cell == PREDATOR else 0.0
            out[b, i, j + 4 * rng_range] = 1.0 if cell == PREY else 0.0
    if dup:
        for j in range(nb):
            out[b, i, nb + j] = out[b, i, j]


@njit(cache=True, inline="always")
def sense_code(grid, b, r, c, rng_range) -> int:
    """The ``8 * R`` sensor bits of a robot at ``(r, c)`` packed into an int.

    Bit ``i`` of the result is sensor bit ``i`` of :func:`sense_bits`.
    """
    h, w = grid.shape[1], grid.shape[2]
    code = 0
    for d in range(4):
        dr, dc = DR[d], DC[d]
        rr, cc = r, c
        for k in range(1, rng_range + 1):
            rr = wrap(rr + dr, h)
            cc = wrap(cc + dc, w)
            cell = grid[b, rr, cc]
            i = d * rng_range + k - 1
            if cell == PREDATOR:
                code |= 1 << i
            elif cell == PREY:
                code |= 1 << (4 * rng_range + i)
    return code


@njit(cache=True, inline="always")
def observe_world(b, grid, pred, sensor_range, dup, out):
    """Observations of world ``b``'s predators into ``out[b]`` (N, D)."""
    for i in range(pred.shape[1]):
        sense_bits(grid, b, pred[b, i, 0], pred[b, i, 1], sensor_range, out, i, dup)


@njit(cache=True, parallel=True)
def observe_batch(grid, pred, sensor_range, dup, out):
    """Observations of every predator of every world into ``out`` (B, N, D)."""
    for b in prange(pred.shape[0]):
        observe_world(b, grid, pred, sensor_range, dup, out)


@njit(cache=True)
def observe_batch_serial(grid, pred, sensor_range, dup, out):
    """:func:`observe_batch` on one thread (small batches: no thread start-up)."""
    for b in range(pred.shape[0]):
        observe_world(b, grid, pred, sensor_range, dup, out)


@njit(cache=True, inline="always")
def _torus_dist(r1, c1, r2, c2, h, w) -> int:
    dr = abs(r1 - r2)
    dc = abs(c1 - c2)
    return min(dr, h - dr) + min(dc, w - dc)


@njit(cache=True)
def move_prey(b, grid, prey, prey_range, seen, rng, random_ties):
    """Each prey of world ``b`` flees, in index order (RULES.md, Prey policy).

    ``seen`` is a scratch ``(4 * prey_range, 2)`` array. Ties between equally
    good candidates go by the priority left > right > up > down > stay, or,
    with ``random_ties`` (the option ``prey_ties="random"``), uniformly.
    """
    h, w = grid.shape[1], grid.shape[2]
    for m in range(prey.shape[1]):
        r, c = prey[b, m, 0], prey[b, m, 1]
        n_seen = 0
        for d in range(4):
            for k in range(1, prey_range + 1):
                rr, cc = wrap(r + DR[d] * k, h), wrap(c + DC[d] * k, w)
                if grid[b, rr, cc] == PREDATOR:
                    seen[n_seen, 0] = rr
                    seen[n_seen, 1] = cc
                    n_seen += 1
        # Candidates in priority order left, right, up, down, stay; strict '>'
        # keeps the earliest of tied candidates.
        best_d = 4
        best_score = -1
        n_best = 0
        for d in range(5):
            if d < 4:
                rr, cc = wrap(r + DR[d], h), wrap(c + DC[d], w)
                if grid[b, rr, cc] != EMPTY:
                    continue
            else:
                rr, cc = r, c
            score = 0
            for s in range(n_seen):
                score += _torus_dist(rr, cc, seen[s, 0], seen[s, 1], h, w)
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
            rr, cc = wrap(r + DR[best_d], h), wrap(c + DC[best_d], w)
            grid[b, r, c] = EMPTY
            grid[b, rr, cc] = PREY
            prey[b, m, 0] = rr
            prey[b, m, 1] = cc


@njit(cache=True)
def move_predators(b, grid, pred, actions, rng, random_order, order):
    """Apply world ``b``'s predator moves one at a time; blocked moves stay.

    ``order`` is a scratch int array of length N. With ``random_order`` a fresh
    uniform permutation is drawn from the world's generator every step.
    """
    h, w = grid.shape[1], grid.shape[2]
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
        a = actions[i]
        if a == 0:
            continue
        r, c = pred[b, i, 0], pred[b, i, 1]
        rr, cc = wrap(r + DR[a - 1], h), wrap(c + DC[a - 1], w)
        if grid[b, rr, cc] == EMPTY:
            grid[b, r, c] = EMPTY
            grid[b, rr, cc] = PREDATOR
            pred[b, i, 0] = rr
            pred[b, i, 1] = cc


@njit(cache=True)
def score_world(b, grid, pred, prey, actions, encircled, w_adj, w_eat, rewards, adjacent):
    """Rewards of world ``b`` after the moves: ``f1 * w_adj + f2 * w_eat``.

    Fills ``rewards[b]`` and ``adjacent[b]``; returns the team's sum.
    """
    h, w = grid.shape[1], grid.shape[2]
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


@njit(cache=True)
def step_world(
    b, actions, grid, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, prey_range,
    w_adj, w_eat, order, seen, prey_random=False,
):
    """One full step of world ``b`` (RULES.md, One step); updates the metrics.

    Returns the number of prey encircled after the step.
    """
    move_predators(b, grid, pred, actions, rng, random_order, order)
    move_prey(b, grid, prey, prey_range, seen, rng, prey_random)
    t[b] += 1
    n_enc = 0
    new_events = 0
    for m in range(prey.shape[1]):
        was = encircled[b, m]
        e = is_encircled(grid, b, prey[b, m, 0], prey[b, m, 1])
        encircled[b, m] = e
        n_enc += e
        if e and not was:
            new_events += 1
    team_reward[b] += score_world(
        b, grid, pred, prey, actions, encircled, w_adj, w_eat, rewards, adjacent
    )
    if n_enc > 0:
        captured_steps[b] += 1
        if first_capture[b] < 0:
            first_capture[b] = t[b]
    capture_events[b] += new_events
    return n_enc


@njit(cache=True, parallel=True)
def step_batch(
    actions, grid, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, prey_range,
    w_adj, w_eat, prey_random=False,
):
    """Step every world of the batch; ``actions`` is (B, N). Returns n encircled (B,)."""
    n_worlds, n = pred.shape[0], pred.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    order = np.empty((n_worlds, n), dtype=np.int64)
    seen = np.empty((n_worlds, 4 * prey_range, 2), dtype=np.int64)
    # Worlds are independent (each has its own generator), so the parallel loop
    # gives the same result on any number of threads.
    for b in prange(n_worlds):
        n_enc[b] = step_world(
            b, actions[b], grid, pred, prey, rng, t, encircled, team_reward,
            captured_steps, capture_events, first_capture, rewards, adjacent,
            random_order, prey_range, w_adj, w_eat, order[b], seen[b], prey_random,
        )
    return n_enc


@njit(cache=True)
def step_batch_serial(
    actions, grid, pred, prey, rng, t, encircled, team_reward, captured_steps,
    capture_events, first_capture, rewards, adjacent, random_order, prey_range,
    w_adj, w_eat, prey_random=False,
):
    """:func:`step_batch` on one thread (small batches: no thread start-up)."""
    n_worlds, n = pred.shape[0], pred.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    seen = np.empty((4 * prey_range, 2), dtype=np.int64)
    for b in range(n_worlds):
        n_enc[b] = step_world(
            b, actions[b], grid, pred, prey, rng, t, encircled, team_reward,
            captured_steps, capture_events, first_capture, rewards, adjacent,
            random_order, prey_range, w_adj, w_eat, order, seen, prey_random,
        )
    return n_enc


@njit(cache=True)
def place_batch(mask, grid, pred, prey, rng, t, encircled):
    """Randomly re-place every world ``b`` with ``mask[b]``; reset its clock."""
    h, w = grid.shape[1], grid.shape[2]
    cells = np.empty(h * w, dtype=np.int64)
    for b in range(pred.shape[0]):
        if mask[b]:
            place_world(b, grid, pred, prey, rng, cells)
            t[b] = 0
            update_encircled(b, grid, prey, encircled)
