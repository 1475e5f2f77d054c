"""The one-prey class-evaluation episode (evolution.fast_episode) against the general one.

A world whose robots all run one network, with one prey, plays through
``fast_episode``; the same world with its robots alternating between two identical
copies of the network plays through the general step (``step_world``) and the
per-robot decision. Every result must be equal bit for bit, over random games
(sizes, orders, prey policies, reward weights, frozen robots, the end at the first
capture) and random networks, through ``run_episodes`` and through the class
evaluation's kept caches (a second call on the filled caches too).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution import episodes as K
from evolution.decision import CACHE_SIZE
from evolution.evaluate import _empty_batch
from evolution.fast_episode import fast_applies
from evolution.network import NetworkSpec, brain, decode, random_genomes
from pursuit_env import kernels as PK
from pursuit_env.config import PursuitConfig
from pursuit_env.rng import seed_worlds

configs = st.builds(
    PursuitConfig,
    grid_size=st.sampled_from([5, 7, 10, (6, 9), (12, 8), (5, 11)]),
    n_predators=st.integers(1, 14),
    n_prey=st.just(1),
    sensor_range=st.integers(1, 2),
    prey_sensor_range=st.integers(1, 2),
    max_cycles=st.integers(1, 25),
    move_order=st.sampled_from(["random", "index"]),
    prey_policy=st.sampled_from(["paper", "random_ties", "random_walk", "linear", "stationary"]),
    reward_adjacent=st.sampled_from([1.0, 0.0, -0.0, -0.5, 0.3, 2.0]),
    reward_eat=st.sampled_from([1.0, 0.0, -0.0, 5.0, -1.25]),
    end_on_capture=st.booleans(),
)

specs = st.builds(
    NetworkSpec,
    n_descriptors=st.integers(2, 120),
    mapping=st.sampled_from(["ignore", "modulo"]),
    activation=st.sampled_from(["identity", "tanh", "relu", "step"]),
    ties=st.sampled_from(["lowest", "random"]),
    bias=st.booleans(),
)


def _lineups(n_worlds, n):
    shared = np.repeat(2 * np.arange(n_worlds), n).reshape(n_worlds, n)
    # Robot i on copy i % 2: the networks differ by number, so the general path plays.
    general = shared + (np.arange(n) % 2)[None, :]
    return shared, general


def _play(nets, net_of, seeds, frozen, env, spec):
    out = _empty_batch(*net_of.shape)
    K.run_episodes_serial(K.Lineup(net_of, seeds, frozen), nets, brain(spec), PK.rules(env), out)
    return out


def _equal(a, b):
    for field in a._fields:
        x, y = getattr(a, field), getattr(b, field)
        # Bit for bit, signed zeros included.
        assert np.array_equal(np.asarray(x).view(np.int64), np.asarray(y).view(np.int64)), field


@settings(max_examples=40, deadline=None)
@given(env=configs, spec=specs, seed=st.integers(0, 2**31), p_frozen=st.sampled_from([0.0, 0.3]))
def test_fast_episodes_equal_the_general_step(env, spec, seed, p_frozen):
    assert fast_applies(PK.rules(env))
    n_worlds, n = 6, env.n_predators
    rng = np.random.default_rng(seed)
    genomes = random_genomes(spec, (n_worlds,), rng)
    nets = decode(np.repeat(genomes, 2, axis=0), spec, fold_copy=True, prune=True).kernel_view()
    frozen = rng.random((n_worlds, n)) < p_frozen
    shared, general = _lineups(n_worlds, n)
    seeds = seed_worlds(seed, n_worlds, 0)
    _equal(_play(nets, shared, seeds, frozen, env, spec),
           _play(nets, general, seeds, frozen, env, spec))


@settings(max_examples=15, deadline=None)
@given(env=configs, seed=st.integers(0, 2**31))
def test_class_evaluation_on_kept_caches_equals_the_general_step(env, seed):
    spec = NetworkSpec()
    n_genomes, n_ep, n = 3, 4, env.n_predators
    rng = np.random.default_rng(seed)
    genomes = random_genomes(spec, (n_genomes,), rng)
    nets = decode(np.repeat(genomes, 2, axis=0), spec, fold_copy=True, prune=True).kernel_view()
    worlds = n_genomes * n_ep
    shared = np.repeat(2 * np.arange(n_genomes), n_ep * n).reshape(worlds, n)
    general = shared + (np.arange(n) % 2)[None, :]
    frozen = np.zeros((worlds, n), np.bool_)
    seeds = seed_worlds(seed, worlds, 0)
    want = _play(nets, general, seeds, frozen, env, spec)
    cache = np.full((2 * n_genomes, CACHE_SIZE), -1, np.int64)
    for _ in range(2):  # empty caches, then the filled ones
        out = _empty_batch(worlds, n)
        K.run_class_episodes_serial(n_ep, K.Lineup(shared, seeds, frozen), nets, brain(spec),
                                    PK.rules(env), out, cache)
        _equal(out, want)

