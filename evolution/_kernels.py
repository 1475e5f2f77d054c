"""Compiled kernels of the GA: genome decoding, the sparse forward pass, fused
episode evaluation on the game's own step function, and the genetic operators.

Node numbering (``docs/rules.md``): inputs 0..31, hidden 32..52, outputs 53..57, and an
optional bias node 58 that always outputs 1.

A decoded network is a list of *edges* ``(from, to, weight)`` sorted by ``to``
(then ``from``), duplicates already summed (the paper's ``matrix[from][to] +=
weight``). Because the net is feed-forward and hidden nodes only feed higher
hidden nodes, visiting edges in ``to`` order computes every node after all its
inputs. Inputs are binary sensor bits, so an input edge costs one bit test.
With the paper's 32 inputs (bits 16..31 an exact copy of 0..15) edges from the
copy are folded onto the original bit at decode time: the same sum, half the
tests.

Every random draw uses a SplitMix64 generator per run (``rng[r]``) or per world,
so a run's result depends only on its own seed, never on how many runs are
evolved in lockstep or on which machine.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, prange
from numba.extending import intrinsic

from pursuit_env import kernels as G
from pursuit_env.rng import randint, uniform01  # noqa: F401 - uniform01 re-exported

N_INPUT = 32
HIDDEN0 = 32
N_HIDDEN = 21
OUTPUT0 = 53
N_OUTPUT = 5
BIAS = 58
N_NODES = 59  # including the bias node
DESCRIPTOR_BITS = 20
FIELD_BITS = 7
WEIGHT_BITS = 6

ACT_IDENTITY, ACT_TANH, ACT_RELU, ACT_STEP = 0, 1, 2, 3
# Batches smaller than this run on the calling thread: starting the thread team
# costs more than it saves, and far more when the CPUs are busy.
PARALLEL_MIN = 64
MAP_IGNORE, MAP_MODULO = 0, 1


@njit(cache=True, inline="always")
def _field(bits, g, start, width) -> int:
    v = 0
    for i in range(width):
        v = (v << 1) | bits[g, start + i]
    return v


@njit(cache=True)
def _decode_one(bits, g, n_desc, mapping, use_bias, fold, weight_scale, mat):
    """Fill the dense (N_NODES, N_NODES) ``mat`` of genome ``g``; return #active."""
    mat[:, :] = 0.0
    n_active = 0
    n_sources = OUTPUT0 + (1 if use_bias else 0)  # inputs, hidden, [bias]
    for d in range(n_desc):
        base = d * DESCRIPTOR_BITS
        f = _field(bits, g, base, FIELD_BITS)
        t = _field(bits, g, base + FIELD_BITS, FIELD_BITS)
        sign = bits[g, base + 2 * FIELD_BITS]
        mag = _field(bits, g, base + 2 * FIELD_BITS + 1, WEIGHT_BITS - 1)
        if mapping == MAP_MODULO:
            f = f % n_sources
            if f == OUTPUT0:  # the extra source slot is the bias node
                f = BIAS
            t = HIDDEN0 + t % (N_HIDDEN + N_OUTPUT)
        else:
            if f == BIAS and not use_bias:
                continue
            if f >= OUTPUT0 and f != BIAS:
                continue  # out of an output, or names no node
            if t < HIDDEN0 or t >= BIAS:
                continue  # into an input, or names no node
        # Feed-forward only: hidden -> hidden must go to a higher number.
        if HIDDEN0 <= f < OUTPUT0 and t < OUTPUT0 and t <= f:
            continue
        if fold and 16 <= f < N_INPUT:
            f -= 16
        w = mag * weight_scale
        if sign:
            w = -w
        mat[f, t] += w
        n_active += 1
    return n_active


@njit(cache=True)
def _decode_sparse(bits, g, n_desc, mapping, use_bias, fold, weight_scale, prune, t_src, t_dst,
                   t_w, t_soff):
    """Decode genome ``g`` into row ``g`` of the scratch edge arrays; return #edges."""
    mat = np.empty((N_NODES, N_NODES), np.float64)
    _decode_one(bits, g, n_desc, mapping, use_bias, fold, weight_scale, mat)
    # Prune hidden nodes with no path to an output: they cannot change the
    # action, so their edges (and activations) are dropped. Exact.
    useful = np.zeros(N_NODES, np.bool_)
    useful[OUTPUT0:BIAS] = True
    if not prune:
        useful[HIDDEN0:OUTPUT0] = True
    for h in range(OUTPUT0 - 1, HIDDEN0 - 1, -1):
        for t in range(h + 1, BIAS):
            if useful[t] and mat[h, t] != 0.0:
                useful[h] = True
                break
    # Edges in source order (inputs, hidden, bias: numeric order) with each
    # source's range in ``t_soff``, so a forward pass visits only the edges of
    # the input bits that are set.
    c = 0
    for f in range(N_NODES):
        t_soff[g, f] = c
        for t in range(HIDDEN0, BIAS):
            if useful[t] and mat[f, t] != 0.0:
                t_src[g, c] = f
                t_dst[g, c] = t
                t_w[g, c] = mat[f, t]
                c += 1
    t_soff[g, N_NODES] = c
    return c


@njit(cache=True, parallel=True)
def _decode_all_parallel(bits, n_desc, mapping, use_bias, fold, weight_scale, prune, t_src, t_dst,
                         t_w, t_soff, counts):
    for g in prange(bits.shape[0]):
        counts[g + 1] = _decode_sparse(bits, g, n_desc, mapping, use_bias, fold, weight_scale,
                                       prune, t_src, t_dst, t_w, t_soff)


@njit(cache=True)
def _decode_all_serial(bits, n_desc, mapping, use_bias, fold, weight_scale, prune, t_src, t_dst,
                       t_w, t_soff, counts):
    for g in range(bits.shape[0]):
        counts[g + 1] = _decode_sparse(bits, g, n_desc, mapping, use_bias, fold, weight_scale,
                                       prune, t_src, t_dst, t_w, t_soff)


def decode_population(bits, n_desc, mapping, use_bias, fold, weight_scale, prune=False):
    """Decode genomes ``bits`` (G, L) into sparse edge lists.

    ``prune`` drops edges into hidden nodes that have no path to an output
    (they cannot change the action): for playing, not for reading the matrix.

    Returns ``(ptr, soff, src, dst, w)``: edges of genome ``g`` are
    ``ptr[g]:ptr[g + 1]``, sorted by source then destination, those of source
    node ``f`` at ``soff[g, f]:soff[g, f + 1]``; zero-sum entries (and
    duplicates, summed) are merged as ``matrix[from][to] += w``.
    """
    n = bits.shape[0]
    k = max(n_desc, 1)
    t_src = np.empty((n, k), np.int64)
    t_dst = np.empty((n, k), np.int64)
    t_w = np.empty((n, k), np.float64)
    t_soff = np.zeros((n, N_NODES + 1), np.int64)
    counts = np.zeros(n + 1, np.int64)
    kernel = _decode_all_parallel if n >= PARALLEL_MIN else _decode_all_serial
    kernel(bits, n_desc, mapping, use_bias, fold, weight_scale, prune, t_src, t_dst, t_w, t_soff,
           counts)
    ptr = np.cumsum(counts)
    keep = np.arange(k)[None, :] < counts[1:, None]
    soff = t_soff + ptr[:-1, None]
    return ptr, soff, t_src[keep], t_dst[keep], t_w[keep]


@intrinsic
def _cttz(typingctx, x):
    """LLVM's count-trailing-zeros of a (non-zero) integer."""

    def codegen(context, builder, signature, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))

    return x(x), codegen


@njit(cache=True, inline="always")
def _lowest_bit(x) -> int:
    """Index of the lowest set bit of ``x > 0``."""
    return _cttz(np.int64(x))


TANH_MEMO_BITS = 10


@njit(cache=True)
def new_tanh_memo() -> np.ndarray:
    """An empty memo for :func:`forward`: (2, 2**TANH_MEMO_BITS) keys (NaN) and values."""
    return np.full((2, 1 << TANH_MEMO_BITS), np.nan)


@njit(cache=True, inline="always")
def _tanh(x, memo):
    """``math.tanh(x)`` through a direct-mapped memo (keys ``memo[0]``, values ``memo[1]``).

    Exact: a hit returns what ``math.tanh`` gave for the very same ``x``. It
    pays because hidden pre-activations are sums of a few weights from a small
    grid (integer magnitudes times the weight scale), so the same values recur
    in every network, and libm's tanh costs more than a lookup.
    """
    if not (-1e12 < x < 1e12):  # also NaN: no memo
        return math.tanh(x)
    k = np.uint64(np.int64(x * 65536.0)) * np.uint64(0x9E3779B97F4A7C15)
    slot = np.int64(k >> np.uint64(64 - TANH_MEMO_BITS))
    if memo[0, slot] == x:
        return memo[1, slot]
    y = math.tanh(x)
    memo[0, slot] = x
    memo[1, slot] = y
    return y


@njit(cache=True, inline="always")
def _activate(x, act, memo):
    if act == ACT_TANH:
        return _tanh(x, memo)
    if act == ACT_RELU:
        return x if x > 0.0 else 0.0
    if act == ACT_STEP:
        return 1.0 if x > 0.0 else 0.0
    return x


@njit(cache=True, _nrt=False)
def forward(code, g, soff, dst, w, act, vals, memo):
    """Evaluate network ``g`` on packed input bits ``code``; fill ``vals``.

    ``memo`` is a tanh memo (:func:`new_tanh_memo`), one per thread.

    ``vals`` (N_NODES,) receives the hidden nodes' pre-activations and the raw
    output sums (outputs are linear: the action is their argmax). Inputs are
    binary, so only the edges of the set bits (and the bias) are visited; then
    each hidden node, in increasing number, is activated once all its inputs
    are in (feed-forward: they all come from lower numbers) and sends its value
    on. A hidden node with no incoming edge has act(0) = 0 for every
    activation offered.
    """
    for i in range(HIDDEN0, BIAS):
        vals[i] = 0.0
    vals[BIAS] = 1.0
    for e in range(soff[g, BIAS], soff[g, BIAS + 1]):
        vals[dst[e]] += w[e]
    bits = code
    while bits:  # the set input bits, lowest first (the summation order is fixed)
        f = _lowest_bit(bits)
        bits &= bits - 1
        for e in range(soff[g, f], soff[g, f + 1]):
            vals[dst[e]] += w[e]
    for h in range(HIDDEN0, OUTPUT0):
        lo, hi = soff[g, h], soff[g, h + 1]
        if lo == hi or vals[h] == 0.0:
            continue  # act(0) = 0 for every activation offered
        x = _activate(vals[h], act, memo)
        if x != 0.0:
            for e in range(lo, hi):
                vals[dst[e]] += w[e] * x


@njit(cache=True, inline="always")
def output_mask(vals) -> int:
    """Bit ``k`` set for every output ``k`` that holds the largest value."""
    best = vals[OUTPUT0]
    for k in range(1, N_OUTPUT):
        best = max(best, vals[OUTPUT0 + k])
    mask = 0
    for k in range(N_OUTPUT):
        if vals[OUTPUT0 + k] == best:
            mask |= 1 << k
    return mask


# For each tie mask: how many outputs are tied, and the j-th tied output
# (table lookups instead of data-dependent loops in the hottest code).
TIE_COUNT = np.array([bin(m).count("1") for m in range(1 << N_OUTPUT)], np.int64)
TIE_OUTPUT = np.zeros((1 << N_OUTPUT, N_OUTPUT), np.int64)
for _m in range(1, 1 << N_OUTPUT):
    _tied = [k for k in range(N_OUTPUT) if (_m >> k) & 1]
    TIE_OUTPUT[_m, : len(_tied)] = _tied


@njit(cache=True, inline="always")
def pick(mask, random_ties, rng, b) -> int:
    """The action from a tie mask: the lowest tied output, or a uniform one.

    A random draw is made only when there is a real tie and ``random_ties``.
    """
    n_tied = TIE_COUNT[mask]
    j = randint(rng, b, n_tied) if (random_ties and n_tied > 1) else 0
    return TIE_OUTPUT[mask, j]


@njit(cache=True, inline="always")
def choose_action(vals, random_ties, rng, b) -> int:
    """Index of the largest output; ties to the lowest or uniformly at random."""
    return pick(output_mask(vals), random_ties, rng, b)


CACHE_BITS = 10
CACHE_SIZE = 1 << CACHE_BITS
MASK_BITS = N_OUTPUT  # a cache entry is ``code << MASK_BITS | tie mask``; -1 is empty


@njit(cache=True, inline="always")
def cache_slot(code) -> int:
    """Slot of sensor ``code`` in a direct-mapped action cache (multiplicative hash)."""
    return ((code * 0x9E3779B1) & 0xFFFFFFFF) >> (32 - CACHE_BITS)


class Nets(NamedTuple):
    """Decoded networks as the kernels read them (see ``evolution.network.Networks``).

    Attributes:
        soff: (G, N_NODES + 1) offsets of each source node's edges.
        dst: (E,) edge destinations. w: (E,) edge weights.
    """

    soff: np.ndarray
    dst: np.ndarray
    w: np.ndarray


class Brain(NamedTuple):
    """How a network's outputs become an action.

    Attributes:
        act: hidden activation code (``ACT_*``).
        random_ties: ties between the largest outputs go uniformly at random
            (else to the lowest index).
    """

    act: int
    random_ties: bool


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


@njit(cache=True, inline="always")
def decide_mask(code, g, nets, act, vals, memo) -> int:
    """Tie mask of network ``g``'s largest outputs for sensor ``code`` (see :func:`output_mask`)."""
    forward(code, g, nets.soff, nets.dst, nets.w, act, vals, memo)
    return output_mask(vals)


@njit(cache=True, inline="always")
def decide(code, g, nets, brain, vals, memo, rng, b) -> int:
    """The action network ``g`` takes on sensor ``code``: the one decision rule of every
    network-driven robot (the GA's episodes, evolved teams, replays).

    ``vals`` (N_NODES,) and ``memo`` are scratch; a tie draw comes from ``rng[b]``.
    """
    return pick(decide_mask(code, g, nets, brain.act, vals, memo), brain.random_ties, rng, b)


class Scratch(NamedTuple):
    """Working arrays of one episode: a batch of one world, reused episode after episode.

    One per thread (see :func:`new_scratch`); the episode code allocates nothing.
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


@njit(cache=True)
def new_scratch(n, rules) -> Scratch:
    """A :class:`Scratch` for ``n`` robots in the game of ``rules``."""
    hw = rules.rc.shape[0]
    m = rules.n_prey
    world = G.World(
        np.zeros((1, hw), np.int8), np.zeros((1, n, 2), np.int64), np.zeros((1, m, 2), np.int64),
        np.zeros(1, np.uint64), np.zeros(1, np.int64), np.zeros((1, m), np.bool_),
        np.zeros(1, np.float64), np.zeros(1, np.int64), np.zeros(1, np.int64),
        np.zeros(1, np.int64), np.zeros((1, m), np.int64),
    )
    return Scratch(
        world, G.new_scratch(n, rules), np.zeros((1, n), np.float64), np.zeros((1, n), np.bool_),
        np.zeros(n, np.int64), np.zeros(N_NODES, np.float64), np.zeros(n, np.int64),
        np.zeros(n, np.int64), new_tanh_memo(),
    )


# No NRT: the episode loop allocates nothing, and without the runtime numba
# emits no atomic reference counting for the dozens of arrays the (inlined)
# game step takes each step, which otherwise cost ~15% of an episode.
@njit(cache=True, _nrt=False)
def episode_world(b, net_of, world_rng, frozen, nets, brain, rules, out, cache, crow, s):
    """Play world ``b``'s whole episode (see :func:`run_episodes`) in scratch ``s``.

    When every robot runs one network, ``cache[crow]`` is its action cache
    (row of ``CACHE_SIZE`` packed entries, kept by the caller).
    """
    n = net_of.shape[1]
    w = s.world
    rng, actions, vals = w.rng, s.actions, s.vals
    rng[0] = world_rng[b]
    shared = True
    for i in range(1, n):
        if net_of[b, i] != net_of[b, 0]:
            shared = False
    G.start_world(0, w, rules, s.game.cells)
    codes, entries = s.codes, s.entries
    adjacent = 0
    for _ in range(rules.max_cycles):
        # All robots decide on the same grid: sense all, then look all their
        # codes up (independent loads that overlap), then decide in robot order
        # (the order of the random tie draws).
        for i in range(n):
            codes[i] = G.sense_code(w.grid, 0, G.cell_of(w.pred, 0, i, rules.width), rules.ray)
        if shared:
            for i in range(n):
                entries[i] = cache[crow, cache_slot(codes[i])]
        for i in range(n):
            if frozen[b, i]:
                actions[i] = 0
                continue
            code = codes[i]
            if shared:
                entry = entries[i]
                if (entry >> MASK_BITS) != code:
                    slot = cache_slot(code)
                    entry = cache[crow, slot]  # a robot before may have filled it
                    if (entry >> MASK_BITS) != code:
                        mask = decide_mask(code, net_of[b, i], nets, brain.act, vals, s.memo)
                        entry = (code << MASK_BITS) | mask
                        cache[crow, slot] = entry
                actions[i] = pick(entry & ((1 << MASK_BITS) - 1), brain.random_ties, rng, 0)
            else:
                actions[i] = decide(code, net_of[b, i], nets, brain, vals, s.memo, rng, 0)
        n_enc = G.step_world(0, actions, w, rules, s.game, s.rew, s.adj)
        for i in range(n):
            out.robot_reward[b, i] += s.rew[0, i]
            adjacent += s.adj[0, i]
        if rules.end_on_capture and n_enc > 0:
            break
    out.team_reward[b] = w.team_reward[0]
    out.captured_steps[b] = w.captured_steps[0]
    out.capture_events[b] = w.capture_events[0]
    out.first_capture[b] = w.first_capture[0]
    out.adjacent_steps[b] = adjacent


# Worlds are handed to threads in fixed blocks, each with its own scratch (and,
# for run_episodes, its own action cache); worlds are independent (own
# generator each), so any thread count and any schedule give the same result.
BLOCK = 16


@njit(cache=True)
def _episode_block(lo, hi, net_of, world_rng, frozen, nets, brain, rules, out, s):
    cache = np.empty((1, CACHE_SIZE), np.int64)
    for b in range(lo, hi):
        cache[:] = -1
        episode_world(b, net_of, world_rng, frozen, nets, brain, rules, out, cache, 0, s)


@njit(cache=True, parallel=True)
def run_episodes(net_of, world_rng, frozen, nets, brain, rules, out):
    """Play one whole episode in each world ``b`` (prange over blocks of worlds).

    ``net_of[b, i]`` is the network of ``nets`` driving robot ``i`` in world
    ``b``; ``world_rng[b]`` the world's generator state (placement, move order,
    ties); ``rules`` the game's ``pursuit_env.kernels.Rules``. ``frozen[b, i]``
    robots always EAT (for robustness studies). Results go to ``out``
    (:class:`Episodes`; ``robot_reward`` is added to).

    When all robots of a world share one network (class evaluation) their
    action depends on the sensor bits alone, so each world keeps a small
    direct-mapped cache from sensor code to the outputs' tie mask; the random
    tie draw still happens per decision, so the cache changes no result.
    """
    n_worlds = net_of.shape[0]
    for k in prange((n_worlds + BLOCK - 1) // BLOCK):
        s = new_scratch(net_of.shape[1], rules)
        _episode_block(k * BLOCK, min(n_worlds, (k + 1) * BLOCK), net_of, world_rng, frozen, nets,
                       brain, rules, out, s)


@njit(cache=True)
def run_episodes_serial(net_of, world_rng, frozen, nets, brain, rules, out):
    """:func:`run_episodes` on the calling thread (small batches: no thread team)."""
    _episode_block(0, net_of.shape[0], net_of, world_rng, frozen, nets, brain, rules, out,
                   new_scratch(net_of.shape[1], rules))


@njit(cache=True)
def _class_block(lo, hi, n_ep, net_of, world_rng, frozen, nets, brain, rules, out, cache, s):
    for k in range(lo, hi):
        for e in range(n_ep):
            b = k * n_ep + e
            episode_world(b, net_of, world_rng, frozen, nets, brain, rules, out, cache,
                          net_of[b, 0], s)


@njit(cache=True, parallel=True)
def run_class_episodes(n_ep, net_of, world_rng, frozen, nets, brain, rules, out, cache):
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
    n_genomes = net_of.shape[0] // n_ep
    per = max(1, BLOCK // n_ep)
    for j in prange((n_genomes + per - 1) // per):
        s = new_scratch(net_of.shape[1], rules)
        _class_block(j * per, min(n_genomes, (j + 1) * per), n_ep, net_of, world_rng, frozen,
                     nets, brain, rules, out, cache, s)


@njit(cache=True)
def run_class_episodes_serial(n_ep, net_of, world_rng, frozen, nets, brain, rules, out, cache):
    """:func:`run_class_episodes` on the calling thread."""
    _class_block(0, net_of.shape[0] // n_ep, n_ep, net_of, world_rng, frozen, nets, brain, rules,
                 out, cache, new_scratch(net_of.shape[1], rules))


@njit(cache=True, inline="always")
def _row_differs(s, a, b) -> bool:
    for j in range(a.shape[1]):
        if a[s, j] != b[s, j]:
            return True
    return False


@njit(cache=True, parallel=True)
def rows_differ(slots, a, b, out):
    """``out[k]``: row ``slots[k]`` of ``a`` differs from that of ``b`` (early exit per row)."""
    for k in prange(slots.shape[0]):
        out[k] = _row_differs(slots[k], a, b)


@njit(cache=True)
def rows_differ_serial(slots, a, b, out):
    """:func:`rows_differ` on the calling thread."""
    for k in range(slots.shape[0]):
        out[k] = _row_differs(slots[k], a, b)


@njit(cache=True)
def _sync_slot(s, bits, stored, n_desc, mapping, use_bias, fold, weight_scale, src, dst, w,
               soff, cache):
    same = True
    for j in range(bits.shape[1]):
        if bits[s, j] != stored[s, j]:
            same = False
            break
    if same:
        return
    stored[s, :] = bits[s, :]
    _decode_sparse(bits, s, n_desc, mapping, use_bias, fold, weight_scale, True, src, dst, w,
                   soff)
    base = s * src.shape[1]  # row-relative edge offsets -> offsets into the flat rows
    for f in range(soff.shape[1]):
        soff[s, f] += base
    cache[s, :] = -1


@njit(cache=True, parallel=True)
def sync_networks(slots, bits, stored, n_desc, mapping, use_bias, fold, weight_scale, src, dst,
                  w, soff, cache):
    """Re-decode the genomes ``bits[s]`` (s in ``slots``, distinct) that differ from ``stored[s]``.

    A network store keeps one pruned network per population slot in fixed
    rows of ``n_desc`` edges (``soff`` indexing the flattened rows) and its
    action cache; only slots whose genome changed are decoded again and have
    their cache emptied.
    """
    for k in prange(slots.shape[0]):
        _sync_slot(slots[k], bits, stored, n_desc, mapping, use_bias, fold, weight_scale, src,
                   dst, w, soff, cache)


@njit(cache=True)
def sync_networks_serial(slots, bits, stored, n_desc, mapping, use_bias, fold, weight_scale, src,
                         dst, w, soff, cache):
    """:func:`sync_networks` on the calling thread."""
    for k in range(slots.shape[0]):
        _sync_slot(slots[k], bits, stored, n_desc, mapping, use_bias, fold, weight_scale, src,
                   dst, w, soff, cache)


# -- genetic operators ----------------------------------------------------------


@njit(cache=True)
def mutate(child, rng, r, mp, unit_descriptor):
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
def crossover(p1, p2, c1, c2, rng, r, cp, at_descriptor):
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
def breed(pop, rng, r, i1, i2, cp, mp, at_descriptor, unit_descriptor, c1, c2):
    """Crossover then mutation of parents ``pop[r, i1]``, ``pop[r, i2]`` into c1, c2."""
    crossover(pop[r, i1], pop[r, i2], c1, c2, rng, r, cp, at_descriptor)
    mutate(c1, rng, r, mp, unit_descriptor)
    mutate(c2, rng, r, mp, unit_descriptor)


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
def _total_generation_run(r, pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor):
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
        breed(pop, rng, r, i1, i2, cp, mp, at_descriptor, unit_descriptor, c1, c2)
        new[k] = c1
        k += 1
        if k < p:
            new[k] = c2
            k += 1
    pop[r] = new


@njit(cache=True, parallel=True)
def _total_generation_parallel(pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor):
    for r in prange(pop.shape[0]):
        _total_generation_run(r, pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor)


@njit(cache=True)
def _total_generation_serial(pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor):
    for r in range(pop.shape[0]):
        _total_generation_run(r, pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor)


def total_generation(pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor):
    """Total competition: elitism + roulette pairs, for every run; in place.

    The best genome (ties: lowest index) goes to slot 0 unchanged; the other
    slots are filled by children of roulette-chosen parent pairs.
    """
    serial = pop.shape[0] < PARALLEL_MIN
    kernel = _total_generation_serial if serial else _total_generation_parallel
    kernel(pop, fitness, rng, cp, mp, at_descriptor, unit_descriptor)


@njit(cache=True)
def _tournament_replace_run(r, pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out):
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
    breed(pop, rng, r, sel[0], sel[1], cp, mp, at_descriptor, unit_descriptor, c1, c2)
    pop[r, sel[2]] = c1
    pop[r, sel[3]] = c2
    for k in range(4):
        out[r, k] = sel[k]


@njit(cache=True, parallel=True)
def _tournament_replace_parallel(pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out):
    for r in prange(pop.shape[0]):
        _tournament_replace_run(r, pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out)


@njit(cache=True)
def _tournament_replace_serial(pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out):
    for r in range(pop.shape[0]):
        _tournament_replace_run(r, pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out)


def tournament_replace(pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out):
    """Steady-state tournament for every run; in place.

    ``groups[r]`` is (4, 4) slots, ``fitness[r]`` their fitness (4, 4). The best
    of groups 0 and 1 are parents; the worst of groups 2 and 3 are replaced by
    their two children. ``out[r]`` receives (parent1, parent2, loser1, loser2).
    Ties go to the earliest member of a group.
    """
    serial = pop.shape[0] < PARALLEL_MIN
    kernel = _tournament_replace_serial if serial else _tournament_replace_parallel
    kernel(pop, groups, fitness, rng, cp, mp, at_descriptor, unit_descriptor, out)


@njit(cache=True)
def draw_distinct(rng, r, n, k, out):
    """``k`` distinct uniform integers from ``range(n)`` into ``out`` (partial shuffle)."""
    pool = np.arange(n)
    for i in range(k):
        j = i + randint(rng, r, n - i)
        tmp = pool[i]
        pool[i] = pool[j]
        pool[j] = tmp
        out[i] = pool[i]
