"""The action cache's keys and entries (evolution.decision): a slot and a tag name one code."""

import numpy as np
from numba import njit

from evolution import decision as D
from evolution.evaluate import NetworkStore
from evolution.network import NetworkSpec, random_genomes
from pursuit_env.config import PursuitConfig


@njit(cache=True)
def _keys(codes, wbits):  # noqa: ANN001, ANN202
    out = np.empty((codes.shape[0], 2), np.int64)
    for k in range(codes.shape[0]):
        slot, tag = D.cache_key(codes[k], wbits)
        out[k, 0], out[k, 1] = slot, tag
    return out


def test_every_16_bit_code_has_its_own_slot_and_tag():
    keys = _keys(np.arange(1 << 16, dtype=np.int64), 16)
    assert keys[:, 0].min() == 0 and keys[:, 0].max() == D.CACHE_SIZE - 1
    assert keys[:, 1].min() == 0 and keys[:, 1].max() == (1 << 6) - 1
    # 65,536 codes, 65,536 distinct (slot, tag) pairs: the key is a permutation.
    assert len(np.unique(keys[:, 0] * 64 + keys[:, 1])) == 1 << 16
    # Every slot holds 64 codes: the slots are used evenly.
    assert (np.bincount(keys[:, 0], minlength=D.CACHE_SIZE) == 64).all()


def test_codes_narrower_than_a_slot_take_a_slot_each():
    keys = _keys(np.arange(1 << 8, dtype=np.int64), D.key_bits(8))
    assert (keys[:, 1] == 0).all()
    assert len(np.unique(keys[:, 0])) == 1 << 8


def test_the_entry_type_holds_the_tag_and_the_mask():
    # 16-bit codes: a 6-bit tag and a 5-bit mask, 11 bits: int16.
    assert D.cache_dtype(16) is np.int16 and D.cache_dtype(8) is np.int16
    assert D.cache_dtype(24) is np.int32 and D.cache_dtype(32) is np.int32
    biggest = ((1 << (D.key_bits(16) - D.CACHE_BITS)) - 1) << D.MASK_BITS | ((1 << D.MASK_BITS) - 1)
    assert biggest <= np.iinfo(np.int16).max


def test_a_store_empties_its_caches_for_a_game_of_other_codes():
    spec = NetworkSpec()
    store = NetworkStore(spec, fold=True, n_slots=3, code_bits=16)
    assert store.cache.dtype == np.int16 and store.cache.shape == (3, D.CACHE_SIZE)
    bits = random_genomes(spec, (3,), np.random.default_rng(0))
    store.sync(bits, np.arange(3))
    store.cache[:] = 7  # stand-in for filled caches keyed for 16-bit codes
    narrow = PursuitConfig(sensor_range=1)  # 8-bit codes: other keys
    store.play(np.arange(3), 1, np.arange(3, dtype=np.uint64), narrow)
    assert store.code_bits == 8 and not (store.cache == 7).any()
    store.cache[:] = 7
    store.play(np.arange(3), 1, np.arange(3, dtype=np.uint64), narrow)  # same codes: kept
    assert (store.cache == 7).sum() > 0
