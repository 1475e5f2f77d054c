"""Crossover and mutation (seeded, compiled)."""

import numpy as np
import pytest

from evolution.selection import Operators
from evolution.selection import operators as K
from pursuit_env import rng as PK

L = 2000


def rng(seed=0, n=1):
    return PK.seed_worlds(seed, n, 0)


def test_crossover_point_bounds_and_children():
    p1 = np.zeros(L, np.uint8)
    p2 = np.ones(L, np.uint8)
    c1, c2 = np.empty_like(p1), np.empty_like(p1)
    r = rng()
    points = []
    for _ in range(2000):
        x = K.crossover(p1, p2, c1, c2, r, 0, 1.0, False)
        assert 1 <= x <= L - 1
        assert c1[:x].sum() == 0 and c1[x:].all() and c2[:x].all() and c2[x:].sum() == 0
        points.append(x)
    assert min(points) < 50 and max(points) > L - 50
    for _ in range(300):
        x = K.crossover(p1, p2, c1, c2, r, 0, 1.0, True)
        assert x % 20 == 0 and 20 <= x <= L - 20


def test_crossover_rate():
    p1, p2 = np.zeros(L, np.uint8), np.ones(L, np.uint8)
    c1, c2 = np.empty_like(p1), np.empty_like(p1)
    r = rng(3)
    n = 4000
    crossed = sum(K.crossover(p1, p2, c1, c2, r, 0, 0.6, False) > 0 for _ in range(n))
    assert abs(crossed / n - 0.6) < 0.03
    assert K.crossover(p1, p2, c1, c2, r, 0, 0.0, False) == 0
    np.testing.assert_array_equal(c1, p1)
    np.testing.assert_array_equal(c2, p2)


def test_mutation_zero_and_one():
    g = np.random.default_rng(0).integers(0, 2, L, dtype=np.uint8)
    c = g.copy()
    assert K.mutate(c, rng(), 0, 0.0, False) == 0
    np.testing.assert_array_equal(c, g)
    assert K.mutate(c, rng(), 0, 1.0, False) == L
    np.testing.assert_array_equal(c, 1 - g)
    c = g.copy()
    assert K.mutate(c, rng(), 0, 1.0, True) == L // 20
    diff = (c != g).reshape(-1, 20).sum(axis=1)
    assert (diff == 1).all()


@pytest.mark.parametrize("mp", [0.001, 0.03, 0.2])
def test_bit_mutation_rate(mp):
    r = rng(7)
    flips = [K.mutate(np.zeros(L, np.uint8), r, 0, mp, False) for _ in range(400)]
    expected = mp * L
    assert abs(np.mean(flips) - expected) < 4 * np.sqrt(expected * (1 - mp) / 400) + 0.05


def test_bit_mutation_is_uniform_over_positions():
    r = rng(11)
    hits = np.zeros(L)
    for _ in range(2000):
        c = np.zeros(L, np.uint8)
        K.mutate(c, r, 0, 0.01, False)
        hits += c
    # each position flips with probability 0.01 -> 20 expected hits; halves agree
    assert abs(hits[: L // 2].sum() - hits[L // 2 :].sum()) < 0.1 * hits.sum()


def test_descriptor_mutation_rate():
    r = rng(5)
    flips = [K.mutate(np.zeros(L, np.uint8), r, 0, 0.05, True) for _ in range(1000)]
    assert abs(np.mean(flips) - 0.05 * 100) < 0.3


def test_operators_validation():
    for kw, field in [({"crossover_rate": 1.5}, "crossover_rate"),
                      ({"mutation_rate": -0.1}, "mutation_rate"),
                      ({"mutation_unit": "gene"}, "mutation_unit"),
                      ({"crossover_points": "two"}, "crossover_points")]:
        with pytest.raises(ValueError, match=field):
            Operators(**kw)


def test_seeded_mutation_is_deterministic():
    a, b = np.zeros(L, np.uint8), np.zeros(L, np.uint8)
    K.mutate(a, rng(9), 0, 0.05, False)
    K.mutate(b, rng(9), 0, 0.05, False)
    np.testing.assert_array_equal(a, b)
