"""The compiled plan of a network (evolution.plan) against the general forward pass.

A plan must give exactly the tie mask of ``evolution.decision.decide_mask`` for
every network and code; and an episode whose robots share one network (the
plan and the action cache) must play exactly as the same episode played
through the general per-robot decision (``decide``), which the episode kernel
takes when the robots' networks differ: here two identical copies of one
network, alternating over the robots.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from evolution import decision as D
from evolution import episodes as K
from evolution import plan as P
from evolution.evaluate import _empty_batch
from evolution.layout import N_NODES
from evolution.network import NetworkSpec, brain, decode, random_genomes
from pursuit_env import kernels as PK
from pursuit_env.config import PursuitConfig
from pursuit_env.rng import seed_worlds


@njit(cache=True)
def _masks(codes, nets, act, plan_way):  # noqa: ANN001, ANN202
    """Masks of every network on every code: ``plan_way`` via plans, else the forward pass."""
    n_nets = nets.soff.shape[0]
    out = np.empty((n_nets, codes.shape[0]), np.int64)
    vals, memo, p = np.zeros(N_NODES), D.new_tanh_memo(), P.new_plan()
    for g in range(n_nets):
        if plan_way:
            P.build_plan(g, nets, act, p, memo)
        for k in range(codes.shape[0]):
            if plan_way:
                out[g, k] = P.plan_mask(codes[k], p, act, memo)
            else:
                out[g, k] = D.decide_mask(codes[k], g, nets, act, vals, memo)
    return out


specs = st.builds(
    NetworkSpec,
    n_descriptors=st.integers(2, 160),
    mapping=st.sampled_from(["ignore", "modulo"]),
    activation=st.sampled_from(["identity", "tanh", "relu", "step"]),
    weight_scale=st.sampled_from([0.125, 0.1, 0.37, 1.0, 3.0]),
    ties=st.sampled_from(["lowest", "random"]),
    bias=st.booleans(),
)


@settings(max_examples=40, deadline=None)
@given(spec=specs, fold=st.booleans(), prune=st.booleans(), seed=st.integers(0, 2**31))
def test_plan_mask_equals_the_forward_pass(spec, fold, prune, seed):
    rng = np.random.default_rng(seed)
    nets = decode(random_genomes(spec, (6,), rng), spec, fold_copy=fold, prune=prune).kernel_view()
    # Every 16-bit code would be 65,536 per network; the zero code, single bits,
    # the full code and random codes of every density cover the plan's paths.
    codes = np.concatenate([
        [0, 0xFFFF, 0xFFFFFFFF], 1 << np.arange(32),
        rng.integers(0, 1 << 16, 200), rng.integers(0, 1 << 32, 50),
        (rng.random((200, 16)) < 0.15) @ (1 << np.arange(16)),
    ]).astype(np.int64)
    act = brain(spec).act
    assert np.array_equal(_masks(codes, nets, act, True), _masks(codes, nets, act, False))


def test_a_hand_built_network_through_a_hidden_node():
    # bias -> h32 (+1), input 3 -> h32 (-2), h32 -> output 54 (+1), input 0 -> output 53 (+0.5):
    # on code 0 tanh(1) > 0 makes output 54 the largest; on bit 3 alone tanh(-1) < 0 = the
    # other outputs' sums (a tie of 53, 55, 56, 57); with bits 0 and 3, output 53 wins.
    soff = np.zeros((1, N_NODES + 1), np.int64)
    src = np.array([0, 3, 32, 58])
    dst = np.array([53, 32, 54, 32])
    w = np.array([0.5, -2.0, 1.0, 1.0])
    counts = np.bincount(src, minlength=N_NODES)
    soff[0, 1:] = np.cumsum(counts)
    nets = D.Nets(soff, dst, w)
    codes = np.array([0, 1 << 3, (1 << 3) | 1], np.int64)
    masks = _masks(codes, nets, 1, True)[0]
    assert masks.tolist() == [0b00010, 0b11101, 0b00001]
    assert masks.tolist() == _masks(codes, nets, 1, False)[0].tolist()


def test_the_exact_tanh_table_holds_math_tanh_of_the_grid():
    k = np.arange(-D.TANH_K, D.TANH_K + 1)
    want = np.array([math.tanh(v / D.TANH_STEPS) for v in k])
    assert np.array_equal(D.TANH_TABLE.view(np.uint64), want.view(np.uint64))  # bit for bit


def _hand_nets(edges):  # noqa: ANN001, ANN202
    """One network from ``(src, dst, w)`` triples given in source order."""
    src, dst, w = (np.array(c) for c in zip(*edges))
    soff = np.zeros((1, N_NODES + 1), np.int64)
    soff[0, 1:] = np.cumsum(np.bincount(src, minlength=N_NODES))
    return D.Nets(soff, dst.astype(np.int64), w.astype(np.float64))


def test_a_plan_takes_the_table_only_for_nodes_whose_sums_lie_on_it():
    # h32: bias and bits 0, 1 on the 1/8 grid, magnitudes 1 + 2.5 + 3 <= 32: the table.
    # h33: bit 0 with 0.1 (off the grid); h34: bits 1, 2 with 20 each (40 > 32);
    # h35: fed by h32; every one into output 53 (h33..35 with -1.5, 2, 0.25 too).
    nets = _hand_nets([(0, 32, 2.5), (0, 33, 0.1), (1, 32, -3.0), (1, 34, 20.0),
                       (2, 34, -20.0), (3, 35, 0.5), (32, 35, 1.0), (32, 53, 1.0),
                       (33, 53, -1.5), (34, 54, 2.0), (35, 55, 0.25), (58, 32, 1.0)])
    p = P.new_plan()
    P.build_plan(0, nets, 1, p, D.new_tanh_memo())
    live = p.ints[P.LIVE:P.LIVE + p.ints[P.N_LIVE]].tolist()
    assert live == [32, 33, 34, 35]
    assert p.ints[P.GRID:P.GRID + 4].tolist() == [1, 0, 0, 0]
    codes = np.arange(16, dtype=np.int64)
    assert np.array_equal(_masks(codes, nets, 1, True), _masks(codes, nets, 1, False))


def _play(nets, net_of, seeds, env, spec):
    out = _empty_batch(*net_of.shape)
    lineup = K.Lineup(net_of, seeds, np.zeros(net_of.shape, np.bool_))
    K.run_episodes_serial(lineup, nets, brain(spec), PK.rules(env), out)
    return out


configs = st.builds(
    PursuitConfig,
    grid_size=st.sampled_from([5, 7, 10, (6, 9), (12, 8)]),
    n_predators=st.integers(2, 12),
    n_prey=st.integers(1, 3),
    sensor_range=st.integers(1, 2),
    prey_sensor_range=st.integers(1, 2),
    max_cycles=st.integers(1, 30),
    move_order=st.sampled_from(["random", "index"]),
    prey_policy=st.sampled_from(["paper", "random_ties", "random_walk", "linear", "stationary"]),
)


@settings(max_examples=25, deadline=None)
@given(env=configs, spec=specs, seed=st.integers(0, 2**31))
def test_shared_network_episodes_equal_the_general_decision(env, spec, seed):
    n_worlds, n = 8, env.n_predators
    genomes = random_genomes(spec, (n_worlds,), np.random.default_rng(seed))
    # Networks 2k and 2k + 1 are the same genome: a world whose robots alternate
    # between them plays through ``decide``, robot by robot.
    nets = decode(np.repeat(genomes, 2, axis=0), spec, fold_copy=True, prune=True).kernel_view()
    shared = np.repeat(2 * np.arange(n_worlds), n).reshape(n_worlds, n)
    general = shared + (np.arange(n) % 2)[None, :]
    seeds = seed_worlds(seed, n_worlds, 0)
    a = _play(nets, shared, seeds, env, spec)
    b = _play(nets, general, seeds, env, spec)
    for field in a._fields:
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
