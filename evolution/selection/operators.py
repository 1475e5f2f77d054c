"""The compiled genetic operators the selection methods breed with.

:func:`mutate` and :func:`crossover` act on one genome; :func:`breed` crosses two
parents and mutates both children; :func:`roulette`, :func:`total_generation`,
:func:`tournament_replace` and :func:`draw_distinct` are the selection steps of
the GA methods. The crossover and mutation settings travel as one bundle,
:class:`KernelOperators` (``Operators.kernel_args()`` builds it). Every draw comes
from run ``r``'s own SplitMix64 generator ``rng[r]``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from evolution.layout import DESCRIPTOR_BITS, PARALLEL_MIN
from pursuit_env.rng import randint, uniform01


class KernelOperators(NamedTuple):
    """Crossover and mutation settings as the kernels read them.

    Attributes:
        cp: crossover probability. mp: mutation probability per unit.
        at_descriptor: crossover points only between descriptors.
        unit_descriptor: the mutation unit is a descriptor (one of its bits flips).
    """

    cp: float
    mp: float
    at_descriptor: bool
    unit_descriptor: bool


@njit(cache=True)
def mutate(child, rng, r, mp, unit_descriptor) -> int:
    """Mutate ``child`` (L,) in place; return the number of flipped bits.

    Bit unit: each bit flips with probability ``mp``. Descriptor unit: each
    20-bit descriptor is hit with probability ``mp`` and one uniformly chosen
    bit of it flips. Draws the gaps between hits geometrically, exactly the
    Bernoulli process at a fraction of the cost.
    """
    n_units = child.shape[0] // DESCRIPTOR_BITS if unit_descriptor else child.shape[0]
    if mp <= 0.0:
        return 0
    flips = 0
    if mp >= 1.0:
        for u in range(n_units):
            if unit_descriptor:
                child[u * DESCRIPTOR_BITS + randint(rng, r, DESCRIPTOR_BITS)] ^= 1
            else:
                child[u] ^= 1
            flips += 1
        return flips
    log_q = math.log1p(-mp)
    u = -1
    while True:
        x = uniform01(rng, r)
        u += 1 + int(math.floor(math.log1p(-x) / log_q))
        if u >= n_units:
            break
        if unit_descriptor:
            child[u * DESCRIPTOR_BITS + randint(rng, r, DESCRIPTOR_BITS)] ^= 1
        else:
            child[u] ^= 1
        flips += 1
    return flips


@njit(cache=True)
def crossover(p1, p2, c1, c2, rng, r, cp, at_descriptor) -> int:
    """One-point crossover with probability ``cp``, else copies; return the point.

    The point ``x`` is uniform in 1..L-1 (or on a descriptor boundary with
    ``at_descriptor``); ``c1 = p1[:x] + p2[x:]``, ``c2 = p2[:x] + p1[x:]``.
    Returns 0 when the parents were copied.
    """
    n = p1.shape[0]
    x = 0
    if uniform01(rng, r) < cp:
        if at_descriptor:
            x = DESCRIPTOR_BITS * (1 + randint(rng, r, n // DESCRIPTOR_BITS - 1))
        else:
            x = 1 + randint(rng, r, n - 1)
    cut = x if x > 0 else n  # no crossover: each child copies its own parent
    for i in range(n):
        if i < cut:
            c1[i] = p1[i]
            c2[i] = p2[i]
        else:
            c1[i] = p2[i]
            c2[i] = p1[i]
    return x


@njit(cache=True)
def breed(pop, rng, r, i1, i2, ops, c1, c2) -> None:
    """Crossover then mutation (:class:`KernelOperators` ``ops``) of parents ``pop[r, i1]``,
    ``pop[r, i2]`` into c1, c2."""
    crossover(pop[r, i1], pop[r, i2], c1, c2, rng, r, ops.cp, ops.at_descriptor)
    mutate(c1, rng, r, ops.mp, ops.unit_descriptor)
    mutate(c2, rng, r, ops.mp, ops.unit_descriptor)


@njit(cache=True)
def roulette(fitness, r, rng) -> int:
    """Index drawn with probability proportional to ``fitness[r]`` (uniform if all 0)."""
    p = fitness.shape[1]
    lo = 0.0
    for i in range(p):
        lo = min(lo, fitness[r, i])
    total = 0.0
    for i in range(p):
        total += fitness[r, i] - lo
    if total <= 0.0:
        return randint(rng, r, p)
    x = uniform01(rng, r) * total
    acc = 0.0
    for i in range(p):
        acc += fitness[r, i] - lo
        if x < acc:
            return i
    return p - 1


@njit(cache=True)
def _total_generation_run(r, pop, fitness, rng, ops):
    p, length = pop.shape[1], pop.shape[2]
    new = np.empty((p, length), np.uint8)
    best = 0
    for i in range(1, p):
        if fitness[r, i] > fitness[r, best]:
            best = i
    new[0] = pop[r, best]
    c1 = np.empty(length, np.uint8)
    c2 = np.empty(length, np.uint8)
    k = 1
    while k < p:
        i1 = roulette(fitness, r, rng)
        i2 = roulette(fitness, r, rng)
        breed(pop, rng, r, i1, i2, ops, c1, c2)
        new[k] = c1
        k += 1
        if k < p:
            new[k] = c2
            k += 1
    pop[r] = new


@njit(cache=True, parallel=True)
def _total_generation_parallel(pop, fitness, rng, ops):
    for r in prange(pop.shape[0]):
        _total_generation_run(r, pop, fitness, rng, ops)


@njit(cache=True)
def _total_generation_serial(pop, fitness, rng, ops):
    for r in range(pop.shape[0]):
        _total_generation_run(r, pop, fitness, rng, ops)


def total_generation(pop, fitness, rng, ops) -> None:
    """Total competition: elitism + roulette pairs, for every run; in place.

    The best genome (ties: lowest index) goes to slot 0 unchanged; the other
    slots are filled by children of roulette-chosen parent pairs.
    """
    serial = pop.shape[0] < PARALLEL_MIN
    kernel = _total_generation_serial if serial else _total_generation_parallel
    kernel(pop, fitness, rng, ops)


@njit(cache=True)
def _tournament_replace_run(r, pop, groups, fitness, rng, ops, out):
    length = pop.shape[2]
    sel = np.empty(4, np.int64)
    for gi in range(4):
        k = 0
        for j in range(1, 4):
            better = fitness[r, gi, j] > fitness[r, gi, k]
            worse = fitness[r, gi, j] < fitness[r, gi, k]
            if (gi < 2 and better) or (gi >= 2 and worse):
                k = j
        sel[gi] = groups[r, gi, k]
    c1 = np.empty(length, np.uint8)
    c2 = np.empty(length, np.uint8)
    breed(pop, rng, r, sel[0], sel[1], ops, c1, c2)
    pop[r, sel[2]] = c1
    pop[r, sel[3]] = c2
    for k in range(4):
        out[r, k] = sel[k]


@njit(cache=True, parallel=True)
def _tournament_replace_parallel(pop, groups, fitness, rng, ops, out):
    for r in prange(pop.shape[0]):
        _tournament_replace_run(r, pop, groups, fitness, rng, ops, out)


@njit(cache=True)
def _tournament_replace_serial(pop, groups, fitness, rng, ops, out):
    for r in range(pop.shape[0]):
        _tournament_replace_run(r, pop, groups, fitness, rng, ops, out)


def tournament_replace(pop, groups, fitness, rng, ops, out) -> None:
    """Steady-state tournament for every run; in place.

    ``groups[r]`` is (4, 4) slots, ``fitness[r]`` their fitness (4, 4). The best
    of groups 0 and 1 are parents; the worst of groups 2 and 3 are replaced by
    their two children. ``out[r]`` receives (parent1, parent2, loser1, loser2).
    Ties go to the earliest member of a group.
    """
    serial = pop.shape[0] < PARALLEL_MIN
    kernel = _tournament_replace_serial if serial else _tournament_replace_parallel
    kernel(pop, groups, fitness, rng, ops, out)


@njit(cache=True)
def draw_distinct(rng, r, n, k, out) -> None:
    """``k`` distinct uniform integers from ``range(n)`` into ``out`` (partial shuffle)."""
    pool = np.arange(n)
    for i in range(k):
        j = i + randint(rng, r, n - i)
        tmp = pool[i]
        pool[i] = pool[j]
        pool[j] = tmp
        out[i] = pool[i]
