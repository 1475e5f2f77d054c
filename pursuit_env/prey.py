"""Prey policies: how the rule-based prey moves. The one place that defines them.

``PursuitConfig(prey_policy=...)`` picks one by name; :data:`PREY_POLICIES`
maps each name to the code the kernels dispatch on. Each prey moves after all
predators, in index order, onto a free neighbour or not at all.

==================  ==========================================================
``"paper"``         flee (default): among the free neighbours and staying, the
                    cell with the largest summed torus distance to the
                    predators the prey sees on its four lines (range
                    ``prey_sensor_range``); ties by the fixed priority
                    left > right > up > down > stay
``"random_ties"``   flee as ``"paper"``, ties broken uniformly at random
``"random_walk"``   uniform among the free neighbours and staying
``"linear"``        keeps its heading (drawn uniformly at placement); when the
                    cell ahead is taken it turns to a uniformly drawn free
                    neighbour, or stays if there is none
``"stationary"``    never moves
==================  ==========================================================

A policy may keep one integer per prey between steps in the world's
``prey_memory`` (``"linear"``: its heading). To add a policy: give it a name and
the next code in :data:`PREY_POLICIES`, a branch in :func:`start_prey` if it
needs memory at placement, and a branch in :func:`move_prey`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pursuit_env.geometry import EMPTY, PREDATOR, PREY, cell_of, torus_dist
from pursuit_env.rng import randint

PAPER, RANDOM_TIES, RANDOM_WALK, LINEAR, STATIONARY = 0, 1, 2, 3, 4

#: Name -> kernel code of every prey policy.
PREY_POLICIES = {
    "paper": PAPER,
    "random_ties": RANDOM_TIES,
    "random_walk": RANDOM_WALK,
    "linear": LINEAR,
    "stationary": STATIONARY,
}


@njit(cache=True, inline="always")
def start_prey(b, w, rules):  # noqa: ANN001, ANN201
    """Set world ``b``'s prey memory at placement (after the agents are placed)."""
    for m in range(w.prey.shape[1]):
        if rules.prey_policy == LINEAR:
            w.prey_memory[b, m] = randint(w.rng, b, 4)
        else:
            w.prey_memory[b, m] = -1


@njit(cache=True, inline="always")
def _flee(b, w, rules, x, seen, random_ties):  # noqa: ANN001, ANN202
    """The fleeing prey's choice on flat cell ``x``: 0..3 a direction, 4 stay."""
    g = w.grid
    width = rules.width
    h = g.shape[1] // width
    nbr, rc = rules.nbr, rules.rc
    n_seen = 0
    ux = np.uint64(x)  # unsigned indices: no wrap-around code
    for j in range(rules.prey_ray.shape[1]):
        y = rules.prey_ray[ux, j]
        if g[b, np.uint64(y)] == PREDATOR:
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
            score += torus_dist(rc[y, 0], rc[y, 1], rc[seen[s], 0], rc[seen[s], 1], h, width)
        if score > best_score:
            best_score = score
            best_d = d
            n_best = 1
        elif score == best_score and random_ties:
            # Reservoir sampling: uniform among the tied candidates.
            n_best += 1
            if randint(w.rng, b, n_best) == 0:
                best_d = d
    return best_d


@njit(cache=True, inline="always")
def _random_free(b, w, nbr, x, with_stay):  # noqa: ANN001, ANN202
    """A uniform choice among the free neighbours of ``x`` (and staying): 0..3, or 4."""
    n_free = 0
    for d in range(4):
        n_free += w.grid[b, nbr[x, d]] == EMPTY
    n = n_free + (1 if with_stay else 0)
    if n == 0:
        return 4
    k = randint(w.rng, b, n)
    for d in range(4):
        if w.grid[b, nbr[x, d]] == EMPTY:
            if k == 0:
                return d
            k -= 1
    return 4


@njit(cache=True, inline="always")
def move_prey(b, w, rules, seen):  # noqa: ANN001, ANN201
    """Move each prey of world ``b`` by its policy, in index order.

    ``seen`` is a scratch ``(4 * prey_sensor_range,)`` array.
    """
    policy = rules.prey_policy
    if policy == STATIONARY:
        return
    for m in range(w.prey.shape[1]):
        x = cell_of(w.prey, b, m, rules.width)
        if policy == PAPER or policy == RANDOM_TIES:
            d = _flee(b, w, rules, x, seen, policy == RANDOM_TIES)
        elif policy == RANDOM_WALK:
            d = _random_free(b, w, rules.nbr, x, True)
        else:  # LINEAR
            d = w.prey_memory[b, m]
            if w.grid[b, rules.nbr[x, d]] != EMPTY:
                d = _random_free(b, w, rules.nbr, x, False)
                if d < 4:
                    w.prey_memory[b, m] = d
        if d < 4:
            y = rules.nbr[x, d]
            w.grid[b, x] = EMPTY
            w.grid[b, y] = PREY
            w.prey[b, m, 0] = rules.rc[y, 0]
            w.prey[b, m, 1] = rules.rc[y, 1]
