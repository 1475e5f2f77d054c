"""Compiled genome decoding: genomes into sparse edge lists, and the network store's re-decoding.

A decoded network is a list of *edges* ``(from, to, weight)`` in source order,
duplicates already summed (the paper's ``matrix[from][to] += weight``). Because
the net is feed-forward and hidden nodes only feed higher hidden nodes, a pass
over the sources in increasing number computes every node after all its inputs
(:func:`evolution.decision.forward`). With the paper's 32 inputs (bits 16..31 an
exact copy of 0..15) edges from the copy are folded onto the original bit at
decode time: the same sum, half the tests.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from evolution.layout import (
    BIAS,
    DESCRIPTOR_BITS,
    FIELD_BITS,
    HIDDEN0,
    MAP_MODULO,
    N_HIDDEN,
    N_INPUT,
    N_NODES,
    N_OUTPUT,
    OUTPUT0,
    PARALLEL_MIN,
    WEIGHT_BITS,
)


class DecodeSpec(NamedTuple):
    """How genome bits become a network, as the kernels read it
    (``evolution.network.decode_spec`` builds one from a ``NetworkSpec``).

    Attributes:
        n_desc: descriptors per genome.
        mapping: ``MAP_IGNORE`` or ``MAP_MODULO`` (out-of-range node numbers).
        use_bias: the bias node 58 exists.
        fold: fold inputs 16..31 onto 0..15 (the paper's duplicated inputs).
        weight_scale: weight of one magnitude step.
    """

    n_desc: int
    mapping: int
    use_bias: bool
    fold: bool
    weight_scale: float


class Edges(NamedTuple):
    """Rows of decoded edges, one row per genome (fixed capacity ``n_desc``).

    Attributes:
        src, dst: (G, K) int64 edge sources and destinations. w: (G, K) float64 weights.
        soff: (G, N_NODES + 1) int64, row ``g``'s edges of source ``f`` at
            ``soff[g, f]:soff[g, f + 1]`` (row-relative).
    """

    src: np.ndarray
    dst: np.ndarray
    w: np.ndarray
    soff: np.ndarray


@njit(cache=True, inline="always")
def _field(bits, g, start, width) -> int:
    v = 0
    for i in range(width):
        v = (v << 1) | bits[g, start + i]
    return v


@njit(cache=True)
def _decode_one(bits, g, spec, mat):
    """Fill the dense (N_NODES, N_NODES) ``mat`` of genome ``g``; return #active."""
    mat[:, :] = 0.0
    n_active = 0
    n_sources = OUTPUT0 + (1 if spec.use_bias else 0)  # inputs, hidden, [bias]
    for d in range(spec.n_desc):
        base = d * DESCRIPTOR_BITS
        f = _field(bits, g, base, FIELD_BITS)
        t = _field(bits, g, base + FIELD_BITS, FIELD_BITS)
        sign = bits[g, base + 2 * FIELD_BITS]
        mag = _field(bits, g, base + 2 * FIELD_BITS + 1, WEIGHT_BITS - 1)
        if spec.mapping == MAP_MODULO:
            f = f % n_sources
            if f == OUTPUT0:  # the extra source slot is the bias node
                f = BIAS
            t = HIDDEN0 + t % (N_HIDDEN + N_OUTPUT)
        else:
            if f == BIAS and not spec.use_bias:
                continue
            if f >= OUTPUT0 and f != BIAS:
                continue  # out of an output, or names no node
            if t < HIDDEN0 or t >= BIAS:
                continue  # into an input, or names no node
        # Feed-forward only: hidden -> hidden must go to a higher number.
        if HIDDEN0 <= f < OUTPUT0 and t < OUTPUT0 and t <= f:
            continue
        if spec.fold and 16 <= f < N_INPUT:
            f -= 16
        w = mag * spec.weight_scale
        if sign:
            w = -w
        mat[f, t] += w
        n_active += 1
    return n_active


@njit(cache=True)
def _decode_sparse(bits, g, spec, prune, edges):
    """Decode genome ``g`` into row ``g`` of the scratch :class:`Edges`; return #edges."""
    mat = np.empty((N_NODES, N_NODES), np.float64)
    _decode_one(bits, g, spec, mat)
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
    # source's range in ``soff``, so a forward pass visits only the edges of
    # the input bits that are set.
    c = 0
    for f in range(N_NODES):
        edges.soff[g, f] = c
        for t in range(HIDDEN0, BIAS):
            if useful[t] and mat[f, t] != 0.0:
                edges.src[g, c] = f
                edges.dst[g, c] = t
                edges.w[g, c] = mat[f, t]
                c += 1
    edges.soff[g, N_NODES] = c
    return c


@njit(cache=True, parallel=True)
def _decode_all_parallel(bits, spec, prune, edges, counts):
    for g in prange(bits.shape[0]):
        counts[g + 1] = _decode_sparse(bits, g, spec, prune, edges)


@njit(cache=True)
def _decode_all_serial(bits, spec, prune, edges, counts):
    for g in range(bits.shape[0]):
        counts[g + 1] = _decode_sparse(bits, g, spec, prune, edges)


def decode_population(bits: np.ndarray, spec: DecodeSpec, prune: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Decode genomes ``bits`` (G, L) into sparse edge lists.

    ``prune`` drops edges into hidden nodes that have no path to an output
    (they cannot change the action): for playing, not for reading the matrix.

    Returns ``(ptr, soff, src, dst, w)``: edges of genome ``g`` are
    ``ptr[g]:ptr[g + 1]``, sorted by source then destination, those of source
    node ``f`` at ``soff[g, f]:soff[g, f + 1]``; zero-sum entries (and
    duplicates, summed) are merged as ``matrix[from][to] += w``.
    """
    n = bits.shape[0]
    k = max(spec.n_desc, 1)
    edges = Edges(np.empty((n, k), np.int64), np.empty((n, k), np.int64),
                  np.empty((n, k), np.float64), np.zeros((n, N_NODES + 1), np.int64))
    counts = np.zeros(n + 1, np.int64)
    kernel = _decode_all_parallel if n >= PARALLEL_MIN else _decode_all_serial
    kernel(bits, spec, bool(prune), edges, counts)
    ptr = np.cumsum(counts)
    keep = np.arange(k)[None, :] < counts[1:, None]
    soff = edges.soff + ptr[:-1, None]
    return ptr, soff, edges.src[keep], edges.dst[keep], edges.w[keep]


@njit(cache=True, inline="always")
def _row_differs(s, a, b) -> bool:
    for j in range(a.shape[1]):
        if a[s, j] != b[s, j]:
            return True
    return False


@njit(cache=True, parallel=True)
def rows_differ(slots, a, b, out):  # noqa: ANN001, ANN201
    """``out[k]``: row ``slots[k]`` of ``a`` differs from that of ``b`` (early exit per row)."""
    for k in prange(slots.shape[0]):
        out[k] = _row_differs(slots[k], a, b)


@njit(cache=True)
def rows_differ_serial(slots, a, b, out):  # noqa: ANN001, ANN201
    """:func:`rows_differ` on the calling thread."""
    for k in range(slots.shape[0]):
        out[k] = _row_differs(slots[k], a, b)


@njit(cache=True)
def _sync_slot(s, bits, stored, spec, edges, cache):
    same = True
    for j in range(bits.shape[1]):
        if bits[s, j] != stored[s, j]:
            same = False
            break
    if same:
        return
    stored[s, :] = bits[s, :]
    _decode_sparse(bits, s, spec, True, edges)
    base = s * edges.src.shape[1]  # row-relative edge offsets -> offsets into the flat rows
    for f in range(edges.soff.shape[1]):
        edges.soff[s, f] += base
    cache[s, :] = -1


@njit(cache=True, parallel=True)
def sync_networks(slots, bits, stored, spec, edges, cache):  # noqa: ANN001, ANN201
    """Re-decode the genomes ``bits[s]`` (s in ``slots``, distinct) that differ from ``stored[s]``.

    A network store keeps one pruned network per population slot in fixed
    rows of ``spec.n_desc`` edges (:class:`Edges`, ``soff`` indexing the flattened
    rows) and its action cache; only slots whose genome changed are decoded again
    and have their cache emptied.
    """
    for k in prange(slots.shape[0]):
        _sync_slot(slots[k], bits, stored, spec, edges, cache)


@njit(cache=True)
def sync_networks_serial(slots, bits, stored, spec, edges, cache):  # noqa: ANN001, ANN201
    """:func:`sync_networks` on the calling thread."""
    for k in range(slots.shape[0]):
        _sync_slot(slots[k], bits, stored, spec, edges, cache)
