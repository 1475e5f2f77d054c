"""Selection methods: roulette, elitism, tournaments and their locality."""

import numpy as np
import pytest

from evolution import selection
from evolution.selection import GAState, Operators
from evolution.selection import operators as K
from evolution.selection.tournament_2d import torus_shape
from pursuit_env import rng as PK

P, L = 20, 40


def state(n_runs=1, seed=0):
    pop = np.random.default_rng(seed).integers(0, 2, (n_runs, P, L), dtype=np.uint8)
    return GAState(pop, np.full((n_runs, P), np.nan), PK.seed_worlds(seed, n_runs, 0), 0)


def test_roulette_proportions():
    fit = np.array([[1.0, 0.0, 3.0, 6.0]])
    r = PK.seed_worlds(1, 1, 0)
    counts = np.bincount([K.roulette(fit, 0, r) for _ in range(20000)], minlength=4)
    np.testing.assert_allclose(counts / 20000, [0.1, 0.0, 0.3, 0.6], atol=0.015)
    zero = np.zeros((1, 4))
    counts = np.bincount([K.roulette(zero, 0, r) for _ in range(8000)], minlength=4)
    np.testing.assert_allclose(counts / 8000, 0.25, atol=0.03)


def test_total_competition_keeps_the_elite():
    sel = selection.make("total", P, Operators(crossover_rate=1.0, mutation_rate=0.5,
                                               mutation_unit="bit"))
    s = state()
    asked = sel.ask(s)
    assert asked.tolist() == [list(range(P))]
    fit = np.arange(P, dtype=float)[None] % 7
    best = s.population[0, int(np.argmax(fit[0]))].copy()
    sel.tell(s, asked, fit)
    np.testing.assert_array_equal(s.population[0, 0], best)
    assert s.generation == 1 and s.fitness[0, 0] == 6


@pytest.mark.parametrize("method", ["tournament-random", "tournament-linear", "tournament-2d"])
def test_tournament_groups_winners_losers(method):
    sel = selection.make(method, P, Operators(crossover_rate=0.0, mutation_rate=0.0))
    for seed in range(30):
        s = state(seed=seed)
        before = s.population.copy()
        asked = sel.ask(s)
        groups = asked.reshape(4, 4)
        assert len(set(asked[0].tolist())) == 16  # four disjoint groups of four
        fit = np.random.default_rng(seed).permutation(16).astype(float)[None]
        sel.tell(s, asked, fit)
        f = fit.reshape(4, 4)
        p1, p2 = groups[0, f[0].argmax()], groups[1, f[1].argmax()]
        l1, l2 = groups[2, f[2].argmin()], groups[3, f[3].argmin()]
        assert sel.last_chosen[0].tolist() == [p1, p2, l1, l2]
        changed = np.flatnonzero((s.population[0] != before[0]).any(axis=1))
        assert set(changed.tolist()) <= {l1, l2}
        # no crossover, no mutation: the children are copies of the parents
        np.testing.assert_array_equal(s.population[0, l1], before[0, p1])
        np.testing.assert_array_equal(s.population[0, l2], before[0, p2])
        untouched = [i for i in range(P) if i not in (l1, l2)]
        np.testing.assert_array_equal(s.population[0, untouched], before[0, untouched])


def test_exactly_two_replaced_with_operators():
    sel = selection.make("tournament-2d", P, Operators(crossover_rate=1.0, mutation_rate=0.2,
                                                       mutation_unit="bit"))
    s = state(seed=4)
    before = s.population.copy()
    asked = sel.ask(s)
    sel.tell(s, asked, np.arange(16, dtype=float)[None])
    changed = (s.population[0] != before[0]).any(axis=1)
    assert changed.sum() <= 2
    assert set(np.flatnonzero(changed)) <= set(sel.last_chosen[0, 2:].tolist())


def test_linear_groups_are_consecutive_runs_on_the_ring():
    sel = selection.make("tournament-linear", P, Operators())
    s = state(n_runs=50, seed=2)
    g = sel.ask(s).reshape(-1, 4, 4)
    for runs in g:
        for grp in runs:
            assert all((grp[i + 1] - grp[i]) % P == 1 for i in range(3))
        a, c, b, d = runs  # parents are runs A and C, losers B and D
        assert (b[0] - a[3]) % P == 1 and (c[0] - b[3]) % P == 1 and (d[0] - c[3]) % P == 1


def test_2d_groups_are_blocks_in_a_checkerboard():
    assert torus_shape(20) == (5, 4)
    sel = selection.make("tournament-2d", P, Operators())
    s = state(n_runs=50, seed=3)
    for runs in sel.ask(s).reshape(-1, 4, 4):
        cells = [[(int(x) // 4, int(x) % 4) for x in grp] for grp in runs]
        for blk in cells:  # each group is a 2x2 block of the 5x4 torus
            rows = sorted({r for r, _ in blk})
            cols = sorted({c for _, c in blk})
            assert len(rows) == 2 and len(cols) == 2
            assert (rows[1] - rows[0]) % 5 in (1, 4) and (cols[1] - cols[0]) % 4 in (1, 3)

        def touches(a, b):
            return any((abs(r1 - r2) % 5 in (1, 4) and c1 == c2) or
                       (abs(c1 - c2) % 4 in (1, 3) and r1 == r2)
                       for r1, c1 in a for r2, c2 in b)

        p1, p2, l1, l2 = cells
        assert touches(l1, p1) and touches(l1, p2) and touches(l2, p1) and touches(l2, p2)


def test_random_groups_cover_the_population_uniformly():
    sel = selection.make("tournament-random", P, Operators())
    s = state(n_runs=2000, seed=5)
    counts = np.bincount(sel.ask(s).ravel(), minlength=P)
    np.testing.assert_allclose(counts / counts.sum(), 1 / P, atol=0.006)


def test_bad_method_and_population():
    with pytest.raises(ValueError, match="method must be one of"):
        selection.make("tournament-3d", P, Operators())
    with pytest.raises(ValueError, match="population"):
        selection.make("tournament-2d", 18, Operators())
    with pytest.raises(ValueError, match="population"):
        selection.make("tournament-random", 12, Operators())
