"""Compiled episodes: whole games played by networks, on the game's own step function.

:func:`run_episodes` plays one episode per world, each robot driven by a network;
:func:`run_class_episodes` plays a genome's episodes with all robots on its
network and action caches that outlive the call (the GA's class evaluation).
Both call ``pursuit_env.kernels.step_world``, so the GA plays exactly the env's
game. What is played comes in bundles: :class:`Lineup` (which network drives
which robot in which world), ``Nets`` and ``Brain`` (:mod:`evolution.decision`),
the game's ``Rules``; the results go to :class:`Episodes`.

Every random draw uses each world's own SplitMix64 generator, so a result
depends only on its seed, never on how many worlds are played at once, on how
many threads, or on which machine.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from evolution.decision import (
    CACHE_SIZE,
    MASK_BITS,
    Brain,
    Nets,
    cache_key,
    decide,
    game_key_bits,
    new_tanh_memo,
    pick,
)
from evolution.fast_episode import fast_applies, fast_episode, store_episode
from evolution.layout import N_NODES
from evolution.plan import Plan, build_plan, new_plan, plan_mask, plan_net
from pursuit_env import kernels as G


class Episodes(NamedTuple):
    """Per-world results of a batch of episodes (written by the episode kernels).

    Attributes:
        robot_reward: (B, N) each robot's summed reward.
        team_reward: (B,) float64; captured_steps, capture_events,
        first_capture: (B,) int64.
        adjacent_steps: (B,) int64 robot-steps spent adjacent to a prey (summed
            over the robots and the steps: a behaviour descriptor).
    """

    robot_reward: np.ndarray
    team_reward: np.ndarray
    captured_steps: np.ndarray
    capture_events: np.ndarray
    first_capture: np.ndarray
    adjacent_steps: np.ndarray


class Lineup(NamedTuple):
    """Who plays in each world of a batch.

    Attributes:
        net_of: (B, N) int64, the network driving robot ``i`` in world ``b``.
        world_rng: (B,) uint64 each world's generator state (placement, move order, ties).
        frozen: (B, N) bool, robots that always EAT (robustness studies).
    """

    net_of: np.ndarray
    world_rng: np.ndarray
    frozen: np.ndarray


class Play(NamedTuple):
    """The deciders and the game of a batch (built inside the parallel loops: numba's
    parallel loops take flat bundles only)."""

    nets: Nets
    brain: Brain
    rules: G.Rules


class Scratch(NamedTuple):
    """Working arrays of one episode: a batch of one world, reused episode after episode.

    One per thread (see :func:`new_scratch`); the episode code allocates nothing.
    ``pc``, ``who`` and ``adj4`` are :func:`evolution.fast_episode.fast_episode`'s:
    each robot's flat cell, each cell's robot, the robots beside the prey.
    """

    world: G.World
    game: G.Scratch
    rew: np.ndarray
    adj: np.ndarray
    actions: np.ndarray
    vals: np.ndarray
    codes: np.ndarray
    entries: np.ndarray
    memo: np.ndarray
    plan: Plan
    pc: np.ndarray
    who: np.ndarray
    adj4: np.ndarray


@njit(cache=True)
def new_scratch(n, rules) -> Scratch:  # noqa: ANN001
    """A :class:`Scratch` for ``n`` robots in the game of ``rules``."""
    return Scratch(
        G.new_world(1, n, rules.n_prey, rules.rc.shape[0]), G.new_scratch(n, rules),
        np.zeros((1, n), np.float64), np.zeros((1, n), np.bool_), np.zeros(n, np.int64),
        np.zeros(N_NODES, np.float64), np.zeros(n, np.int64), np.zeros(n, np.int64),
        new_tanh_memo(), new_plan(),
        np.zeros(n, np.int64), np.zeros(rules.rc.shape[0], np.int64), np.zeros(4, np.int64),
    )


# No NRT: the episode loop allocates nothing, and without the runtime numba
# emits no atomic reference counting for the dozens of arrays the (inlined)
# game step takes each step, which otherwise cost ~15% of an episode.
@njit(cache=True, _nrt=False)
def episode_world(b, lineup, play, out, cache, s):  # noqa: ANN001, ANN201
    """Play world ``b``'s whole episode (see :func:`run_episodes`) in scratch ``s``.

    When every robot runs one network, ``cache`` (a row of ``CACHE_SIZE`` packed
    entries, kept by the caller) is its action cache.
    """
    net_of, nets, brain, rules = lineup.net_of, play.nets, play.brain, play.rules
    n = net_of.shape[1]
    w = s.world
    rng, actions, vals = w.rng, s.actions, s.vals
    rng[0] = lineup.world_rng[b]
    shared = True
    for i in range(1, n):
        if net_of[b, i] != net_of[b, 0]:
            shared = False
    G.start_world(0, w, rules, s.game.cells)
    if shared and fast_applies(rules):
        fast_episode(b, lineup, play, out, cache, s)
        return
    codes, entries = s.codes, s.entries
    wbits = game_key_bits(rules)
    adjacent = 0
    for _ in range(rules.max_cycles):
        # All robots decide on the same grid: sense all, then look all their
        # codes up (independent loads that overlap), then decide in robot order
        # (the order of the random tie draws).
        for i in range(n):
            codes[i] = G.sense_code(w.grid, 0, G.cell_of(w.predators, 0, i, rules.width),
                                    rules.ray)
        if shared:
            for i in range(n):
                entries[i] = cache[cache_key(codes[i], wbits)[0]]
        for i in range(n):
            if lineup.frozen[b, i]:
                actions[i] = 0
                continue
            code = codes[i]
            if shared:
                entry = entries[i]
                slot, tag = cache_key(code, wbits)
                if (entry >> MASK_BITS) != tag:
                    entry = np.int64(cache[slot])  # a robot before may have filled it
                    if (entry >> MASK_BITS) != tag:
                        # The plan is built at the network's first miss: an episode
                        # whose codes are all cached needs none.
                        if plan_net(s.plan) != net_of[b, 0]:
                            build_plan(net_of[b, 0], nets, brain.act, s.plan, s.memo)
                        mask = plan_mask(code, s.plan, brain.act, s.memo)
                        entry = (tag << MASK_BITS) | mask
                        cache[slot] = entry
                actions[i] = pick(entry & ((1 << MASK_BITS) - 1), brain.random_ties, rng, 0)
            else:
                actions[i] = decide(code, net_of[b, i], nets, brain, vals, s.memo, rng, 0)
        n_enc = G.step_world(0, actions, w, rules, s.game, s.rew, s.adj)
        for i in range(n):
            out.robot_reward[b, i] += s.rew[0, i]
            adjacent += s.adj[0, i]
        if rules.end_on_capture and n_enc > 0:
            break
    store_episode(b, w, adjacent, out)


# Worlds are handed to threads in fixed blocks, each with its own scratch (and,
# for run_episodes, its own action cache); worlds are independent (own
# generator each), so any thread count and any schedule give the same result.
BLOCK = 16


@njit(cache=True)
def _episode_block(k, lineup, play, out, s):  # noqa: ANN001, ANN202
    """The worlds of block ``k`` (``BLOCK`` worlds from ``k * BLOCK``)."""
    cache = np.empty(CACHE_SIZE, np.int64)
    for b in range(k * BLOCK, min(lineup.net_of.shape[0], (k + 1) * BLOCK)):
        cache[:] = -1
        episode_world(b, lineup, play, out, cache, s)


@njit(cache=True, parallel=True)
def run_episodes(lineup, nets, brain, rules, out):  # noqa: ANN001, ANN201
    """Play one whole episode in each world ``b`` (prange over blocks of worlds).

    ``lineup`` (:class:`Lineup`) says which network of ``nets`` drives robot ``i``
    in world ``b``, the world's generator state, and the frozen robots (they
    always EAT); ``rules`` is the game's ``pursuit_env.kernels.Rules``. Results go
    to ``out`` (:class:`Episodes`; ``robot_reward`` is added to).

    When all robots of a world share one network (class evaluation) their
    action depends on the sensor bits alone, so each world keeps a small
    direct-mapped cache from sensor code to the outputs' tie mask; the random
    tie draw still happens per decision, so the cache changes no result.
    """
    n_worlds = lineup.net_of.shape[0]
    for k in prange((n_worlds + BLOCK - 1) // BLOCK):
        _episode_block(k, lineup, Play(nets, brain, rules), out,
                       new_scratch(lineup.net_of.shape[1], rules))


@njit(cache=True)
def run_episodes_serial(lineup, nets, brain, rules, out):  # noqa: ANN001, ANN201
    """:func:`run_episodes` on the calling thread (small batches: no thread team)."""
    s = new_scratch(lineup.net_of.shape[1], rules)
    play = Play(nets, brain, rules)
    for k in range((lineup.net_of.shape[0] + BLOCK - 1) // BLOCK):
        _episode_block(k, lineup, play, out, s)


@njit(cache=True)
def _class_block(j, n_ep, lineup, play, out, cache, s):  # noqa: ANN001, ANN202
    """The genomes of block ``j`` (``max(1, BLOCK // n_ep)`` genomes of ``n_ep`` episodes)."""
    per = max(1, BLOCK // n_ep)
    n_genomes = lineup.net_of.shape[0] // n_ep
    for k in range(j * per, min(n_genomes, (j + 1) * per)):
        for e in range(n_ep):
            b = k * n_ep + e
            episode_world(b, lineup, play, out, cache[lineup.net_of[b, 0]], s)


@njit(cache=True, parallel=True)
def run_class_episodes(n_ep, lineup, nets, brain, rules, out, cache):  # noqa: ANN001, ANN201
    """Class evaluation with action caches that outlive the call.

    Worlds ``k * n_ep .. k * n_ep + n_ep - 1`` are genome ``k``'s episodes; all
    their robots run network ``net_of[b, 0]``, whose action cache is row
    ``net_of[b, 0]`` of ``cache`` (kept valid by the caller for as long as that
    network is unchanged). One thread plays all episodes of a genome, so no
    cache row is shared between threads; distinct genomes must use distinct
    networks. Results equal :func:`run_episodes` (the cache only saves passes).

    One prange iteration per block of genomes holding at least ``BLOCK``
    episodes (one genome at 16 or more episodes each): called under a parallel
    chunk size of 1 (``evolution.evaluate``), threads take blocks one at a time
    as they finish. Genomes differ in cost (network size, cache misses) and a
    generation asks only a few dozen, so equal contiguous shares leave a thread
    idle; a genome's result does not depend on the thread that plays it.
    """
    n_genomes = lineup.net_of.shape[0] // n_ep
    per = max(1, BLOCK // n_ep)
    for j in prange((n_genomes + per - 1) // per):
        _class_block(j, n_ep, lineup, Play(nets, brain, rules), out, cache,
                     new_scratch(lineup.net_of.shape[1], rules))


@njit(cache=True)
def run_class_episodes_serial(n_ep, lineup, nets, brain, rules, out, cache):  # noqa: ANN001, ANN201
    """:func:`run_class_episodes` on the calling thread."""
    s = new_scratch(lineup.net_of.shape[1], rules)
    play = Play(nets, brain, rules)
    per = max(1, BLOCK // n_ep)
    for j in range((lineup.net_of.shape[0] // n_ep + per - 1) // per):
        _class_block(j, n_ep, lineup, play, out, cache, s)
