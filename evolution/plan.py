"""A network compiled for its decisions: the forward pass on a compact, branch-lean layout.

:func:`evolution.decision.forward` reads a network from the population's shared
edge rows, clears and re-seeds every node, and tests every hidden node on each
call. A :class:`Plan` holds one network laid out for its decisions in two small
contiguous arrays: every node's sum after its bias edge, the input bits' edges,
the live hidden nodes (those with outgoing edges) in increasing number with
their edges, and the tie mask of the all-zero code. :func:`plan_mask` seeds the
sums by one copy, scatters the set bits' edges, then activates each live hidden
node with a non-zero sum and scatters its value.

The result is bit-identical to :func:`evolution.decision.decide_mask`: every
node receives the very same additions in the very same order (the bias, the
input bits lowest first, the hidden nodes in increasing number; floating-point
addition is not associative, so the order is what matters). A contribution the
forward pass skips because an activation is 0 is added here as ``w * 0.0``, a
signed zero, which leaves a sum unchanged (a sum starts at +0.0 or at a weight
and never becomes -0.0).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from evolution.decision import (
    TANH_K,
    TANH_STEPS,
    _activate,
    _lowest_bit,
    _tanh,
    output_mask_at,
    tanh_on_grid,
)
from evolution.layout import ACT_TANH, BIAS, HIDDEN0, N_HIDDEN, N_INPUT, N_NODES, OUTPUT0

#: The most edges a network can have (one per source and destination pair).
MAX_EDGES = (OUTPUT0 + 1) * (BIAS - HIDDEN0)

# Layout of a plan's integer array: the network, its live hidden nodes' count, the
# zero code's mask, input bit f's edges at IN_OFF[f]:IN_OFF[f + 1], the live hidden
# nodes, their edges' ranges and whether their sums lie on tanh's exact table (see
# :func:`_on_grid`), the edges' destinations.
NET, N_LIVE, MASK0, IN_OFF = 0, 1, 2, 3
LIVE = IN_OFF + N_INPUT + 1
LIVE_OFF = LIVE + N_HIDDEN
GRID = LIVE_OFF + N_HIDDEN + 1
DST = GRID + N_HIDDEN
# ... and of its float array: the sums after the bias, the current sums, the weights.
INIT, VALS, W = 0, N_NODES, 2 * N_NODES


class Plan(NamedTuple):
    """One network compiled for :func:`plan_mask` (per thread: :func:`new_plan`).

    Attributes:
        ints: (DST + MAX_EDGES,) int64, the network number at ``NET`` (-1: none) and
            its layout (see the module's offsets).
        floats: (W + MAX_EDGES,) float64, the sums after the bias edges, the sums of
            the current pass, the edge weights.
    """

    ints: np.ndarray
    floats: np.ndarray


@njit(cache=True)
def new_plan() -> Plan:
    """An empty :class:`Plan` (holds no network)."""
    ints = np.zeros(DST + MAX_EDGES, np.int64)
    ints[NET] = -1
    return Plan(ints, np.zeros(W + MAX_EDGES))


@njit(cache=True, inline="always")
def _copy_edges(g, f, nets, p, c) -> int:  # noqa: ANN001
    """Append source ``f``'s edges of network ``g`` to plan ``p`` at ``c``; the new end."""
    for e in range(nets.soff[g, f], nets.soff[g, f + 1]):
        p.ints[DST + c] = nets.dst[e]
        p.floats[W + c] = nets.w[e]
        c += 1
    return c


@njit(cache=True, inline="always")
def _u(i):  # noqa: ANN001, ANN202
    """``i`` as an unsigned index: the plan's indices are never negative, and numba emits
    no wrap-around code (three instructions a load) for an unsigned one."""
    return np.uint64(i)


@njit(cache=True, inline="always")
def _hidden(pi, pf, act, memo, tanh) -> None:  # noqa: ANN001
    """Activate the live hidden nodes in increasing number and send their values on.

    ``tanh``: the activation is tanh (a constant here, so this copy of the loop
    tests nothing per node: about half the sums are 0, an unpredictable branch
    that costs more than the memo's lookup of tanh(0) = 0 and the signed zeros
    it then adds).
    """
    for k in range(pi[N_LIVE]):
        v = pf[_u(VALS + pi[_u(LIVE + k)])]
        if tanh:
            # The same branch every pass of a plan (the predictor learns it): the
            # table is 4 KiB, the memo 64 KiB.
            x = tanh_on_grid(v) if pi[_u(GRID + k)] else _tanh(v, memo)
        elif v != 0.0:  # act(0) = 0 for every activation offered: nothing to send
            x = _activate(v, act, memo)
        else:
            continue
        for e in range(pi[_u(LIVE_OFF + k)], pi[_u(LIVE_OFF + k + 1)]):
            pf[_u(VALS + pi[_u(DST + e)])] += pf[_u(W + e)] * x


# Out of line, on two arrays: inlined into the episode loop, the pass would share
# that large function's registers and reload its state around every node.
@njit(cache=True, _nrt=False)
def _pass(code, pi, pf, act, memo) -> int:  # noqa: ANN001
    """The forward pass on ``code``; the output tie mask."""
    for t in range(HIDDEN0, N_NODES):
        pf[VALS + t] = pf[INIT + t]
    bits = code
    while bits:  # the set input bits, lowest first (the summation order is fixed)
        f = _lowest_bit(bits)
        bits &= bits - 1
        for e in range(pi[_u(IN_OFF + f)], pi[_u(IN_OFF + f + 1)]):
            pf[_u(VALS + pi[_u(DST + e)])] += pf[_u(W + e)]
    if act == ACT_TANH:
        _hidden(pi, pf, act, memo, True)
    else:
        _hidden(pi, pf, act, memo, False)
    return output_mask_at(pf, VALS + OUTPUT0)


@njit(cache=True, inline="always")
def _on_grid(g, nets, p) -> None:  # noqa: ANN001
    """Flag at ``GRID + k`` each live hidden node whose every sum is on tanh's exact table.

    So is a node fed only by input bits and the bias whose weights are whole
    multiples of ``1 / TANH_STEPS`` with magnitudes adding up to at most
    ``TANH_K / TANH_STEPS``: any subset's sum, in any order, is exact (every partial
    sum is such a multiple, representable), so it is ``k / TANH_STEPS`` with
    ``|k| <= TANH_K``. The sums after the pass's seeding (``VALS``) are scratch here.
    """
    soff, pi, pf = nets.soff, p.ints, p.floats
    for t in range(N_NODES):
        pf[VALS + t] = 0.0
    for f in range(N_NODES):
        for e in range(soff[g, f], soff[g, f + 1]):
            t, m = nets.dst[e], nets.w[e] * TANH_STEPS
            fed = f < N_INPUT or f == BIAS
            pf[VALS + t] += abs(m) if (fed and m == np.floor(m)) else np.inf
    for k in range(pi[N_LIVE]):
        pi[GRID + k] = pf[VALS + pi[LIVE + k]] <= TANH_K


@njit(cache=True, _nrt=False)
def build_plan(g, nets, act, p, memo) -> None:  # noqa: ANN001
    """Compile network ``g`` of ``nets`` (:class:`evolution.decision.Nets`) into ``p``.

    ``memo`` is a tanh memo (``evolution.decision.new_tanh_memo``).
    """
    soff, pi, pf = nets.soff, p.ints, p.floats
    for t in range(N_NODES):
        pf[INIT + t] = 0.0
    for e in range(soff[g, BIAS], soff[g, BIAS + 1]):
        pf[INIT + nets.dst[e]] = 0.0 + nets.w[e]
    c = 0
    for f in range(N_INPUT):
        pi[IN_OFF + f] = c
        c = _copy_edges(g, f, nets, p, c)
    pi[IN_OFF + N_INPUT] = c
    k = 0
    for h in range(HIDDEN0, OUTPUT0):
        if soff[g, h + 1] > soff[g, h]:
            pi[LIVE + k] = h
            pi[LIVE_OFF + k] = c
            c = _copy_edges(g, h, nets, p, c)
            k += 1
    pi[LIVE_OFF + k] = c
    pi[N_LIVE] = k
    _on_grid(g, nets, p)
    pi[MASK0] = _pass(0, pi, pf, act, memo)
    pi[NET] = g


@njit(cache=True, inline="always")
def plan_mask(code, p, act, memo) -> int:  # noqa: ANN001
    """The output tie mask of the plan's network on sensor ``code``, bit-identical to
    ``evolution.decision.decide_mask``."""
    if code == 0:
        return p.ints[MASK0]
    return _pass(code, p.ints, p.floats, act, memo)


@njit(cache=True, inline="always")
def plan_net(p) -> int:  # noqa: ANN001
    """The network ``p`` holds (-1: none)."""
    return p.ints[NET]
