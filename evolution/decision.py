"""The compiled decision: a decoded network's forward pass and the action it picks.

:func:`decide` is the one decision rule of every network-driven robot (the GA's
episodes, evolved teams, replays): a sparse forward pass over the edges of the set
input bits (:func:`forward`), the largest outputs as a tie mask
(:func:`output_mask`), and a tie rule (:func:`pick`). Networks come as the
:class:`Nets` bundle, the decision rule as :class:`Brain`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit
from numba.extending import intrinsic

from evolution.layout import ACT_RELU, ACT_STEP, ACT_TANH, BIAS, HIDDEN0, N_OUTPUT, OUTPUT0
from pursuit_env.rng import randint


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


# 4,096 slots (64 KiB): a block of episodes meets a few thousand distinct sums, and
# with 1,024 slots their collisions sent ~8% of the inner loop's time to libm's tanh.
TANH_MEMO_BITS = 12


@njit(cache=True)
def new_tanh_memo() -> np.ndarray:
    """An empty memo for :func:`forward`: (2, 2**TANH_MEMO_BITS) keys (NaN) and values."""
    return np.full((2, 1 << TANH_MEMO_BITS), np.nan)


# The grid of the exact table (:func:`tanh_on_grid`): the default weight scale, 1/8.
# A sum of weights ``m / 8`` (integer m) whose magnitudes add up to at most
# TANH_K / 8 is exactly ``k / 8`` in floating point: every partial sum is.
TANH_STEPS = 8.0
# |k| <= TANH_K, i.e. |x| <= 32 (4 KiB, in L1): past 19.1, tanh is 1.0 anyway.
TANH_K = 256


@njit(cache=True)
def _tanh_table() -> np.ndarray:
    """``math.tanh(k / TANH_STEPS)`` at ``k + TANH_K`` for ``|k| <= TANH_K`` (the
    compiled ``math.tanh``: the one the memo falls back to)."""
    t = np.empty(2 * TANH_K + 1)
    for i in range(2 * TANH_K + 1):
        t[i] = math.tanh((i - TANH_K) / TANH_STEPS)
    return t


TANH_TABLE = _tanh_table()


@njit(cache=True, inline="always")
def tanh_on_grid(x):  # noqa: ANN001, ANN201
    """``math.tanh(x)`` from the exact table, for an ``x`` known to be ``k / TANH_STEPS``
    with ``|k| <= TANH_K`` (``evolution.plan`` proves it per node).

    The table holds ``math.tanh`` of that very float, so the result is the same bit
    for bit (such an ``x`` is never -0.0: a sum of non-zero weights from +0.0).
    """
    return TANH_TABLE[np.uint64(np.int64(x * TANH_STEPS) + TANH_K)]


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
    # Masked by the memo's own length: a caller compiled against another memo size
    # (numba's cache of a module that inlined an older version) stays in bounds.
    slot = (k >> np.uint64(64 - TANH_MEMO_BITS)) & np.uint64(memo.shape[1] - 1)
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
def forward(code, g, nets, act, vals, memo) -> None:
    """Evaluate network ``g`` of :class:`Nets` ``nets`` on packed input bits ``code``; fill ``vals``.

    ``memo`` is a tanh memo (:func:`new_tanh_memo`), one per thread.

    ``vals`` (N_NODES,) receives the hidden nodes' pre-activations and the raw
    output sums (outputs are linear: the action is their argmax). Inputs are
    binary, so only the edges of the set bits (and the bias) are visited; then
    each hidden node, in increasing number, is activated once all its inputs
    are in (feed-forward: they all come from lower numbers) and sends its value
    on. A hidden node with no incoming edge has act(0) = 0 for every
    activation offered.
    """
    soff, dst, w = nets.soff, nets.dst, nets.w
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
def output_mask_at(vals, start) -> int:
    """Bit ``k`` set for every output ``k`` whose value ``vals[start + k]`` is the largest."""
    best = vals[start]
    for k in range(1, N_OUTPUT):
        best = max(best, vals[start + k])
    mask = 0
    for k in range(N_OUTPUT):
        if vals[start + k] == best:
            mask |= 1 << k
    return mask


@njit(cache=True, inline="always")
def output_mask(vals) -> int:
    """Bit ``k`` set for every output ``k`` that holds the largest value."""
    return output_mask_at(vals, OUTPUT0)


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
    um = np.uint64(mask)  # unsigned: no wrap-around code
    n_tied = TIE_COUNT[um]
    j = randint(rng, b, n_tied) if (random_ties and n_tied > 1) else 0
    return TIE_OUTPUT[um, np.uint64(j)]


CACHE_BITS = 10
CACHE_SIZE = 1 << CACHE_BITS
MASK_BITS = N_OUTPUT  # a cache entry is ``tag << MASK_BITS | tie mask``; -1 is empty
# Odd, so multiplying by it modulo 2**W permutes the W-bit codes.
_KEY_MUL = 0x9E3779B1


@njit(cache=True)
def key_bits(code_bits: int) -> int:
    """The width of a cache key for sensor codes of ``code_bits`` bits: at least the slot's,
    at most 63 (``sense_code``'s int64; networks read at most 16 bits:
    ``evolution.evaluate.check_compatible``)."""
    return min(max(code_bits, CACHE_BITS), 63)


def cache_dtype(code_bits: int) -> type:
    """The smallest signed integer type that holds a cache entry for ``code_bits``-bit codes.

    An entry holds the key's tag (``key_bits - CACHE_BITS`` bits) and the tie mask: for
    the default 16-bit codes 11 bits, so a genome's 1,024-slot row is 2 KiB (int16)
    rather than 8 KiB, and a population's rows stay in the core's L2.
    """
    bits = key_bits(int(code_bits)) - CACHE_BITS + MASK_BITS
    return np.int16 if bits <= 15 else np.int32 if bits <= 31 else np.int64


@njit(cache=True, inline="always")
def cache_key(code, wbits):  # noqa: ANN001, ANN201
    """The slot and tag of sensor ``code`` (below ``2**wbits``) in a direct-mapped action
    cache: ``h = code * K mod 2**wbits`` permutes the codes, the slot is its top
    ``CACHE_BITS`` bits and the tag the rest, so a slot and a tag name one code."""
    uw = np.uint64(wbits)
    h = (np.uint64(code) * np.uint64(_KEY_MUL)) & ((np.uint64(1) << uw) - np.uint64(1))
    low = uw - np.uint64(CACHE_BITS)
    return h >> low, np.int64(h & ((np.uint64(1) << low) - np.uint64(1)))


@njit(cache=True, inline="always")
def game_key_bits(rules):  # noqa: ANN001, ANN201
    """:func:`key_bits` of the game of ``rules`` (its codes: two bits per ray cell)."""
    return key_bits(2 * rules.ray.shape[1])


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


@njit(cache=True, inline="always")
def decide_mask(code, g, nets, act, vals, memo) -> int:
    """Tie mask of network ``g``'s largest outputs for sensor ``code`` (see :func:`output_mask`)."""
    forward(code, g, nets, act, vals, memo)
    return output_mask(vals)


@njit(cache=True, inline="always")
def decide(code, g, nets, brain, vals, memo, rng, b) -> int:
    """The action network ``g`` takes on sensor ``code``: the one decision rule of every
    network-driven robot (the GA's episodes, evolved teams, replays).

    ``vals`` (N_NODES,) and ``memo`` are scratch; a tie draw comes from ``rng[b]``.
    """
    return pick(decide_mask(code, g, nets, brain.act, vals, memo), brain.random_ties, rng, b)
