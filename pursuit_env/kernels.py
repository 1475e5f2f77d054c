"""The compiled game: the single source of truth for the rules.

Everything here is a numba ``njit`` function over three small bundles of
arrays, so that a kernel takes a handful of arguments, not two dozen:

- :class:`~pursuit_env.world.World` -- the state of B worlds (a view of a
  :class:`~pursuit_env.core.WorldState`, the grid as flat rows of cells), built
  with the record from the one schema :data:`pursuit_env.world.FIELDS`;
- :class:`Rules` -- everything fixed by a :class:`~pursuit_env.PursuitConfig`:
  the :class:`~pursuit_env.geometry.Geometry` tables, the reward weights, the
  move order, the prey policy, the observation layout, the episode length.
  :func:`rules` is the one translator from a config;
- :class:`Scratch` -- per-thread working arrays (:func:`new_scratch`).

``step_world`` and ``observe_world`` act on world ``b`` of a batch; the batch
functions loop over worlds. The GA's fused episode kernel (``evolution``)
calls the same per-world functions, so the PettingZoo env, the GA, replays,
the scripted teams and the RL baselines all play exactly one game.

The sensing kernels and the observation modes are in
:mod:`pursuit_env.observations` (re-exported here).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit, prange

from pursuit_env.geometry import (  # noqa: F401 - re-exported: the kernels' vocabulary
    DC,
    DR,
    EMPTY,
    PREDATOR,
    PREY,
    Geometry,
    cell_of,
    flat_grid,
    geometry,
    torus_dist,
    wrap,
)
from pursuit_env.observations import (  # noqa: F401 - re-exported: the kernels' vocabulary
    OBSERVATIONS,
    code_of_obs,
    observe_world,
    observe_world_general,
    sense_bits,
    sense_code,
    sensor_bit,
    sensor_index,
)
from pursuit_env.prey import PREY_POLICIES, move_prey, start_prey
from pursuit_env.rng import randint, seed_worlds  # noqa: F401 - re-exported
from pursuit_env.world import World, new_world, view  # noqa: F401 - re-exported: the state bundle

if TYPE_CHECKING:
    from pursuit_env.config import PursuitConfig




class Rules(NamedTuple):
    """The rules of one game, as the kernels read them (built by :func:`rules`).

    The first six fields are the torus' lookup tables, those of
    :class:`~pursuit_env.geometry.Geometry` (flat, not nested: numba's parallel
    loops take a tuple of arrays but not a tuple holding a tuple of arrays).

    Attributes:
        nbr, target, ray, prey_ray, rc, width: see :class:`~pursuit_env.geometry.Geometry`.
        n_prey: prey per world.
        random_order: predators move in a fresh random order each step.
        prey_policy: a code of ``pursuit_env.prey.PREY_POLICIES``.
        w_adj, w_eat: the weights of f1 and f2.
        max_cycles: steps per episode.
        end_on_capture: an episode ends at the first capture.
        observation: the code of the observation mode (``pursuit_env.observations``).
        obs_copies: how many times the sensor block is written into an observation.
        obs_start: where in the observation the first sensor bit goes.
        obs_fast: the layout takes the fast observe loop (``Observation.fast``).
    """

    nbr: np.ndarray
    target: np.ndarray
    ray: np.ndarray
    prey_ray: np.ndarray
    rc: np.ndarray
    width: int
    n_prey: int
    random_order: bool
    prey_policy: int
    w_adj: float
    w_eat: float
    max_cycles: int
    end_on_capture: bool
    observation: int
    obs_copies: int
    obs_start: int
    obs_fast: bool


class Scratch(NamedTuple):
    """Working arrays of one thread's steps (:func:`new_scratch`).

    Attributes:
        order: (N,) the move order. seen: (4 Rp,) the cells a prey sees.
        cells: (H*W,) placement shuffle.
    """

    order: np.ndarray
    seen: np.ndarray
    cells: np.ndarray


@functools.lru_cache(maxsize=64)
def rules(config: PursuitConfig) -> Rules:
    """The :class:`Rules` of a game: the one translator from :class:`PursuitConfig`."""
    return Rules(
        *geometry(config.shape, config.sensor_range, config.prey_sensor_range),
        n_prey=int(config.n_prey),
        random_order=config.move_order == "random",
        prey_policy=int(PREY_POLICIES[config.prey_policy]),
        w_adj=float(config.reward_adjacent),
        w_eat=float(config.reward_eat),
        max_cycles=int(config.max_cycles),
        end_on_capture=bool(config.end_on_capture),
        observation=int(OBSERVATIONS[config.observation].code),
        obs_copies=int(OBSERVATIONS[config.observation].copies),
        obs_start=int(OBSERVATIONS[config.observation].sensor_start),
        obs_fast=bool(OBSERVATIONS[config.observation].fast),
    )


@njit(cache=True)
def new_scratch(n, rules):  # noqa: ANN001, ANN201
    """A :class:`Scratch` for ``n`` predators in the game of ``rules``."""
    return Scratch(np.zeros(n, np.int64), np.zeros(rules.prey_ray.shape[1], np.int64),
                   np.zeros(rules.rc.shape[0], np.int64))


# -- placement ---------------------------------------------------------------------


@njit(cache=True, inline="always")
def is_encircled(g, b, x, nbr):  # noqa: ANN001, ANN201
    """All four neighbours of flat cell ``x`` hold predators."""
    ux = np.uint64(x)  # unsigned indices: no wrap-around code
    for d in range(4):
        if g[b, np.uint64(nbr[ux, d])] != PREDATOR:
            return False
    return True


@njit(cache=True)
def update_encircled(b, w, rules):  # noqa: ANN001, ANN201
    """Recompute ``w.encircled[b, :]`` from the grid; return how many are encircled."""
    k = 0
    for m in range(w.prey.shape[1]):
        e = is_encircled(w.grid, b, cell_of(w.prey, b, m, rules.width), rules.nbr)
        w.encircled[b, m] = e
        k += e
    return k


@njit(cache=True)
def place_world(b, w, rules, cells):  # noqa: ANN001, ANN201
    """Put world ``b``'s agents on distinct uniformly random cells.

    ``cells`` is a scratch array of length ``H * W``. Predators take the first
    draws of a partial Fisher-Yates shuffle, prey the next ones.
    """
    g = w.grid
    hw = g.shape[1]
    n, m = w.predators.shape[1], w.prey.shape[1]
    for i in range(hw):
        cells[i] = i
    g[b, :] = EMPTY
    for i in range(n + m):
        j = i + randint(w.rng, b, hw - i)
        tmp = cells[i]
        cells[i] = cells[j]
        cells[j] = tmp
        x = cells[i]
        if i < n:
            w.predators[b, i, 0] = rules.rc[x, 0]
            w.predators[b, i, 1] = rules.rc[x, 1]
            g[b, x] = PREDATOR
        else:
            w.prey[b, i - n, 0] = rules.rc[x, 0]
            w.prey[b, i - n, 1] = rules.rc[x, 1]
            g[b, x] = PREY


@njit(cache=True)
def begin_episode(b, w, rules):  # noqa: ANN001, ANN201
    """Start world ``b``'s episode on its current placement: clock, prey memory, metrics."""
    w.t[b] = 0
    start_prey(b, w, rules)
    update_encircled(b, w, rules)
    w.team_reward[b] = 0.0
    w.captured_steps[b] = 0
    w.capture_events[b] = 0
    w.first_capture[b] = -1


@njit(cache=True)
def start_world(b, w, rules, cells):  # noqa: ANN001, ANN201
    """Place world ``b`` at random and start its episode."""
    place_world(b, w, rules, cells)
    begin_episode(b, w, rules)


@njit(cache=True)
def start_worlds(mask, w, rules):  # noqa: ANN001, ANN201
    """Place at random and restart every world ``b`` with ``mask[b]``."""
    cells = np.empty(w.grid.shape[1], dtype=np.int64)
    for b in range(w.predators.shape[0]):
        if mask[b]:
            start_world(b, w, rules, cells)


@njit(cache=True)
def begin_episodes(w, rules):  # noqa: ANN001, ANN201
    """:func:`begin_episode` for every world (agents placed by the caller)."""
    for b in range(w.predators.shape[0]):
        begin_episode(b, w, rules)


# -- sensing -----------------------------------------------------------------------


@njit(cache=True, parallel=True)
def observe_batch(w, rules, out):  # noqa: ANN001, ANN201
    """Observations of every predator of every world into ``out`` (B, N, D)."""
    if rules.obs_fast:
        for b in prange(w.predators.shape[0]):
            observe_world(b, w, rules, out)
    else:
        for b in prange(w.predators.shape[0]):
            observe_world_general(b, w, rules, out)


@njit(cache=True)
def observe_batch_serial(w, rules, out):  # noqa: ANN001, ANN201
    """:func:`observe_batch` on one thread (small batches: no thread start-up)."""
    if rules.obs_fast:
        for b in range(w.predators.shape[0]):
            observe_world(b, w, rules, out)
    else:
        for b in range(w.predators.shape[0]):
            observe_world_general(b, w, rules, out)


# -- one step ----------------------------------------------------------------------


@njit(cache=True, inline="always")
def move_predators(b, w, actions, rules, order):  # noqa: ANN001, ANN201
    """Apply world ``b``'s predator moves one at a time; blocked moves stay.

    ``order`` is a scratch int array of length N. With ``rules.random_order``
    a fresh uniform permutation is drawn from the world's generator every step.
    """
    g, pred = w.grid, w.predators
    n = pred.shape[1]
    for i in range(n):
        order[i] = i
    if rules.random_order:
        for i in range(n - 1, 0, -1):
            j = randint(w.rng, b, i + 1)
            tmp = order[i]
            order[i] = order[j]
            order[j] = tmp
    for s in range(n):
        # Cells, actions and robot numbers are never negative: as unsigned indices
        # they need no wrap-around code on this chain of dependent loads.
        i = np.uint64(order[s])
        x = np.uint64(cell_of(pred, b, i, rules.width))
        y = np.uint64(rules.target[x, np.uint64(actions[i])])
        # EAT aims at the robot's own, non-empty cell, so it stays like any
        # blocked move.
        z = y if g[b, y] == EMPTY else x
        g[b, x] = EMPTY
        g[b, z] = PREDATOR
        pred[b, i, 0] = rules.rc[z, 0]
        pred[b, i, 1] = rules.rc[z, 1]


@njit(cache=True, inline="always")
def score_world(b, w, actions, rules, rewards, adjacent):  # noqa: ANN001, ANN201
    """Rewards of world ``b`` after the moves: ``f1 * w_adj + f2 * w_eat``.

    Fills ``rewards[b]`` and ``adjacent[b]``; returns the team's sum.
    """
    width = rules.width
    h = w.grid.shape[1] // width
    pred, prey = w.predators, w.prey
    total = 0.0
    for i in range(pred.shape[1]):
        r, c = pred[b, i, 0], pred[b, i, 1]
        adj = False
        eat = False
        for m in range(prey.shape[1]):
            if torus_dist(r, c, prey[b, m, 0], prey[b, m, 1], h, width) == 1:
                adj = True
                if w.encircled[b, m] and actions[i] == 0:
                    eat = True
        rew = (rules.w_adj if adj else 0.0) + (rules.w_eat if eat else 0.0)
        rewards[b, i] = rew
        adjacent[b, i] = adj
        total += rew
    return total


@njit(cache=True, inline="always")
def step_world(b, actions, w, rules, s, rewards, adjacent):  # noqa: ANN001, ANN201
    """One full step of world ``b``: predators move, then the prey, then rewards.

    ``actions`` is world ``b``'s (N,) actions, ``s`` a :class:`Scratch`;
    ``rewards`` and ``adjacent`` (B, N) receive row ``b``. Updates the
    episode metrics; returns the number of prey encircled after the step.
    """
    move_predators(b, w, actions, rules, s.order)
    move_prey(b, w, rules, s.seen)
    w.t[b] += 1
    n_enc = 0
    new_events = 0
    for m in range(w.prey.shape[1]):
        was = w.encircled[b, m]
        e = is_encircled(w.grid, b, cell_of(w.prey, b, m, rules.width), rules.nbr)
        w.encircled[b, m] = e
        n_enc += e
        if e and not was:
            new_events += 1
    w.team_reward[b] += score_world(b, w, actions, rules, rewards, adjacent)
    if n_enc > 0:
        w.captured_steps[b] += 1
        if w.first_capture[b] < 0:
            w.first_capture[b] = w.t[b]
    w.capture_events[b] += new_events
    return n_enc


# No NRT: without the runtime numba emits no atomic reference counting for the
# arrays the inlined step takes, which otherwise costs a large part of a step.
@njit(cache=True, _nrt=False)
def _step_block(k, actions, w, rules, s, rewards, adjacent, n_enc):  # noqa: ANN001, ANN202
    """Step the worlds of block ``k`` (``STEP_BLOCK`` worlds from ``k * STEP_BLOCK``)."""
    for b in range(k * STEP_BLOCK, min(w.predators.shape[0], (k + 1) * STEP_BLOCK)):
        n_enc[b] = step_world(b, actions[b], w, rules, s, rewards, adjacent)


# Worlds per block of the parallel step (each block has its own scratch).
STEP_BLOCK = 16


@njit(cache=True, parallel=True)
def step_batch(actions, w, rules, rewards, adjacent):  # noqa: ANN001, ANN201
    """Step every world of the batch; ``actions`` is (B, N). Returns n encircled (B,)."""
    n_worlds, n = w.predators.shape[0], w.predators.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    # Worlds are independent (each has its own generator), so the parallel loop
    # gives the same result on any number of threads.
    for k in prange((n_worlds + STEP_BLOCK - 1) // STEP_BLOCK):
        _step_block(k, actions, w, rules, new_scratch(n, rules), rewards, adjacent, n_enc)
    return n_enc


@njit(cache=True)
def step_batch_serial(actions, w, rules, rewards, adjacent):  # noqa: ANN001, ANN201
    """:func:`step_batch` on one thread (small batches: no thread start-up)."""
    n_worlds, n = w.predators.shape[0], w.predators.shape[1]
    n_enc = np.zeros(n_worlds, dtype=np.int64)
    s = new_scratch(n, rules)
    for k in range((n_worlds + STEP_BLOCK - 1) // STEP_BLOCK):
        _step_block(k, actions, w, rules, s, rewards, adjacent, n_enc)
    return n_enc
