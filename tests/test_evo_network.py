"""Decoding descriptor genomes and the forward pass (paper Tables 1-2, docs/rules.md).

Every spec here names its mapping and bias: the expected matrices are worked
out by hand for those, whatever the project's defaults become.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution import decision as K
from evolution import layout as L
from evolution.network import (
    NetworkSpec,
    decode,
    encode_descriptor,
    encode_genome,
    forward_reference,
)

SPEC = NetworkSpec(
    n_descriptors=2,
    weight_scale=1.0,
    activation="identity",
    ties="lowest",
    mapping="ignore",
    bias=False,
)


def test_paper_worked_example_is_inactive():
    # 0000000 0000001 100001: from 0 to 1, weight -1 -> feeds an input: ignored.
    bits = np.array([int(c) for c in "00000000000001100001"], np.uint8)
    assert bits.tolist() == encode_descriptor(0, 1, -1).tolist()
    g = np.concatenate([bits, encode_descriptor(127, 127, 0)])
    nets = decode(g[None], NetworkSpec(n_descriptors=2, mapping="ignore", bias=False))
    assert len(nets.src) == 0


def test_fields_are_big_endian_with_sign_bit():
    d = encode_descriptor(5, 40, -3)
    assert "".join(map(str, d)) == "00001010101000100011"
    spec = NetworkSpec(n_descriptors=2, weight_scale=1.0, mapping="ignore", bias=False)
    m = decode(encode_genome([(5, 40, -3)], 2)[None], spec).matrix(0)
    assert m[5, 40] == -3 and np.count_nonzero(m) == 1


def test_hand_built_matrix_and_repeats_add_up():
    g = encode_genome([(0, 32, 3), (0, 32, 2), (32, 53, -1), (33, 57, 31)], 4)
    m = decode(
        g[None], NetworkSpec(n_descriptors=4, weight_scale=1.0, mapping="ignore", bias=False)
    ).matrix(0)
    expected = np.zeros_like(m)
    expected[0, 32] = 5
    expected[32, 53] = -1
    expected[33, 57] = 31
    np.testing.assert_array_equal(m, expected)


def test_weight_scale_applies():
    g = encode_genome([(1, 40, 8)], 2)
    m = decode(
        g[None], NetworkSpec(n_descriptors=2, weight_scale=0.125, mapping="ignore", bias=False)
    ).matrix(0)
    assert m[1, 40] == 1.0


@pytest.mark.parametrize(
    "src,dst",
    [
        (0, 5),  # into an input
        (53, 54),  # out of an output
        (60, 53),  # names no node (from)
        (3, 100),  # names no node (to)
        (40, 40),  # hidden to itself
        (45, 33),  # hidden to a lower hidden
        (58, 40),  # bias node without bias=True
    ],
)
def test_inactive_descriptors_are_ignored(src, dst):
    g = encode_genome([(src, dst, 5)], 2)
    assert len(decode(g[None], SPEC).src) == 0


def test_valid_edges_kept():
    g = encode_genome([(31, 52, 1), (33, 34, 1), (52, 57, 1)], 3)
    m = decode(
        g[None], NetworkSpec(n_descriptors=3, weight_scale=1.0, mapping="ignore", bias=False)
    ).matrix(0)
    assert m[31, 52] == 1 and m[33, 34] == 1 and m[52, 57] == 1


def test_bias_node_only_with_bias():
    g = encode_genome([(58, 53, 4)], 2)
    assert len(decode(g[None], NetworkSpec(n_descriptors=2, mapping="ignore", bias=False)).src) == 0
    m = decode(
        g[None], NetworkSpec(n_descriptors=2, bias=True, weight_scale=1.0, mapping="ignore")
    ).matrix(0)
    assert m[58, 53] == 4


def test_modulo_mapping():
    # from 100 % 53 = 47 (hidden), to 32 + 127 % 26 = 32 + 23 = 55 (output 'right').
    g = encode_genome([(100, 127, 2), (0, 5, 1)], 2)
    m = decode(
        g[None], NetworkSpec(n_descriptors=2, mapping="modulo", weight_scale=1.0, bias=False)
    ).matrix(0)
    assert m[47, 55] == 2
    assert m[0, 32 + 5 % 26] == 1
    # With the bias the 54th source slot is node 58: 53 % 54 = 53 -> bias.
    g = encode_genome([(53, 0, 1)], 2)
    m = decode(
        g[None], NetworkSpec(n_descriptors=2, mapping="modulo", bias=True, weight_scale=1.0)
    ).matrix(0)
    assert m[58, 32] == 1


def test_fold_copy_moves_duplicate_inputs():
    g = encode_genome([(16 + 3, 40, 2), (3, 40, 1)], 2)
    m = decode(
        g[None],
        NetworkSpec(n_descriptors=2, weight_scale=1.0, mapping="ignore", bias=False),
        fold_copy=True,
    ).matrix(0)
    assert m[3, 40] == 3 and m[19, 40] == 0


def forward_compiled(genome, spec, inputs16, prune=True):
    nets = decode(genome[None], spec, fold_copy=True, prune=prune)
    code = sum(int(b) << i for i, b in enumerate(inputs16))
    vals = np.zeros(L.N_NODES)
    K.forward(
        code,
        0,
        nets.kernel_view(),
        {"identity": 0, "tanh": 1, "relu": 2, "step": 3}[spec.activation],
        vals,
        K.new_tanh_memo(),
    )
    return vals[L.OUTPUT0 : L.BIAS]


def test_forward_on_hand_set_weights():
    # in0 -> h32 (w 2), in1 -> h32 (w -1), h32 -> EAT (w 3), in1 -> left (w 1), h32 -> h33 (1),
    # h33 -> up (w -2); identity activation.
    g = encode_genome(
        [(0, 32, 2), (1, 32, -1), (32, 53, 3), (1, 54, 1), (32, 33, 1), (33, 56, -2)], 6
    )
    spec = NetworkSpec(
        n_descriptors=6, activation="identity", weight_scale=1.0, mapping="ignore", bias=False
    )
    out = forward_compiled(g, spec, [1, 1] + [0] * 14)
    # h32 = 2 - 1 = 1; h33 = 1; EAT = 3; left = 1; up = -2.
    np.testing.assert_allclose(out, [3, 1, 0, -2, 0])
    out = forward_compiled(
        g,
        NetworkSpec(
            n_descriptors=6, activation="relu", weight_scale=1.0, mapping="ignore", bias=False
        ),
        [0, 1] + [0] * 14,
    )
    # h32 = relu(-1) = 0; left = 1.
    np.testing.assert_allclose(out, [0, 1, 0, 0, 0])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    activation=st.sampled_from(["identity", "tanh", "relu", "step"]),
    mapping=st.sampled_from(["ignore", "modulo"]),
    bias=st.booleans(),
)
def test_compiled_forward_matches_dense_reference(seed, activation, mapping, bias):
    rng = np.random.default_rng(seed)
    spec = NetworkSpec(
        n_descriptors=60, activation=activation, mapping=mapping, bias=bias, weight_scale=0.25
    )
    g = rng.integers(0, 2, spec.genome_bits, dtype=np.uint8)
    bits16 = rng.integers(0, 2, 16)
    dense = decode(g[None], spec).matrix(0)
    ref = forward_reference(dense, np.concatenate([bits16, bits16]), activation, bias)
    np.testing.assert_allclose(forward_compiled(g, spec, bits16), ref, atol=1e-9)
    np.testing.assert_allclose(forward_compiled(g, spec, bits16, prune=False), ref, atol=1e-9)


def test_prune_drops_only_dead_ends():
    # 0 -> h40 -> EAT is live; 1 -> h41 leads nowhere; 2 -> h42 -> h43 -> (nothing).
    g = encode_genome([(0, 40, 1), (40, 53, 1), (1, 41, 1), (2, 42, 1), (42, 43, 1)], 5)
    spec = NetworkSpec(n_descriptors=5, weight_scale=1.0, mapping="ignore", bias=False)
    full, pruned = decode(g[None], spec), decode(g[None], spec, prune=True)
    assert len(full.src) == 5
    assert sorted(zip(pruned.src.tolist(), pruned.dst.tolist())) == [(0, 40), (40, 53)]


def test_spec_validation_names_field():
    for kw, field in [
        ({"n_descriptors": 1}, "n_descriptors"),
        ({"mapping": "wrap"}, "mapping"),
        ({"activation": "sigmoid"}, "activation"),
        ({"ties": "first"}, "ties"),
        ({"weight_scale": 0}, "weight_scale"),
        ({"bias": 1}, "bias"),
    ]:
        with pytest.raises(ValueError, match=field):
            NetworkSpec(**kw)
