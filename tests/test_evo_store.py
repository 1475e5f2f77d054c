"""The network store (class evaluation across generations) changes no result.

``Evaluator`` keeps each population slot's decoded network and action cache
between generations and re-decodes only changed genomes. These tests replay a
steady-state and a total-competition GA and check every generation's fitness
against a fresh decode-and-play of the same genomes, and that the store
refreshes exactly the slots whose genome changed.
"""

from __future__ import annotations

import numpy as np
import pytest

from evolution import layout as K
from evolution.evaluate import Evaluator, NetworkStore, play
from evolution.network import NetworkSpec, decode, random_genomes
from evolution.trainer import Evolution, EvolveConfig, derived_seed


def fresh_fitness(ev: Evaluator, population, asked, seeds):
    """What the evaluator must return: decode the asked genomes now, play them."""
    n_runs, p, _ = population.shape
    k, e, n = asked.shape[1], ev.episodes, ev.env.n_predators
    genomes = population[np.arange(n_runs)[:, None], asked]
    nets = decode(genomes, ev.spec, ev.fold, prune=True)
    net_of = np.repeat(np.arange(n_runs * k), e)[:, None].repeat(n, axis=1)
    res = play(nets, net_of, ev.world_seeds(seeds, k).reshape(-1), ev.env, ev.spec)
    bonus = ev.capture_bonus * res.captured_steps
    return (res.team_reward + bonus).reshape(n_runs, k, e).mean(axis=2)


@pytest.mark.parametrize("method,episodes", [("tournament-2d", 1), ("tournament-random", 2),
                                             ("total", 1)])
def test_store_matches_fresh_decoding_every_generation(method, episodes):
    evo = Evolution(EvolveConfig(method=method, generations=25, capture_bonus=2.0,
                                 episodes_per_generation=episodes), [3, 4, 5])
    for g in range(25):
        state = evo.state
        asked = evo.selection.ask(state)
        seeds = np.array([derived_seed(s, g) for s in evo.run_seeds], np.int64)
        want = fresh_fitness(evo.evaluator, state.population, asked, seeds)
        got = evo.evaluator(state.population, asked, seeds)
        np.testing.assert_array_equal(got.fitness, want)
        evo.selection.tell(state, asked, got.fitness)  # advances state.generation


def test_store_redecodes_only_changed_slots():
    spec = NetworkSpec()
    bits = random_genomes(spec, (6,), np.random.default_rng(0))
    store = NetworkStore(spec, fold=True, n_slots=6)
    store.sync(bits, np.arange(6))
    np.testing.assert_array_equal(store.stored, bits)
    store.cache[:] = 7  # stand-in for filled caches
    bits[2, 5] ^= 1
    store.sync(bits, np.arange(6))
    assert (store.cache[2] == -1).all()
    assert (np.delete(store.cache, 2, axis=0) == 7).all()
    # The refreshed row holds the decoded network of the new genome.
    nets = decode(bits[2:3], spec, fold_copy=True, prune=True)
    lo = store.soff[2, 0]
    cnt = store.soff[2, K.N_NODES] - lo
    np.testing.assert_array_equal(store.dst.reshape(-1)[lo:lo + cnt], nets.dst)
    np.testing.assert_array_equal(store.w.reshape(-1)[lo:lo + cnt], nets.w)
    np.testing.assert_array_equal(store.soff[2] - lo, nets.soff[0] - nets.soff[0, 0])


def test_a_genome_asked_twice_still_scores_right():
    cfg = EvolveConfig(generations=1)
    evo = Evolution(cfg, [9])
    pop = evo.state.population
    asked = np.array([[0, 0, 1, 2]])
    seeds = np.array([123], np.int64)
    got = evo.evaluator(pop, asked, seeds)
    np.testing.assert_array_equal(got.fitness, fresh_fitness(evo.evaluator, pop, asked, seeds))
