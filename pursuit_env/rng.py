"""The project's one random number generator: SplitMix64, compiled and in numpy.

Every random draw of the game (placements, move orders, the prey's choices),
of the GA (operators, tournaments) and of the scripted teams comes from a
SplitMix64 state of 64 bits kept in an array, one per world or per run. A
draw depends only on that state, so results never depend on the batch size,
the thread count or the machine.

- :func:`next_u64`, :func:`randint`, :func:`uniform01` advance ``rng[b]``
  (numba ``njit``, inlined into the kernels).
- :func:`seed_worlds` gives the generator states of worlds ``offset ..`` of a
  seed; world ``b``'s state depends only on ``(seed, b)``.
- :func:`mix` is SplitMix64's finaliser (a 64-bit hash); :func:`mix_array`
  the same on numpy ``uint64`` arrays, for Python-side keys.
"""

from __future__ import annotations

import numpy as np
from numba import njit

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
M1 = np.uint64(0xBF58476D1CE4E5B9)
M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def mix(z: np.uint64) -> np.uint64:
    """SplitMix64's finaliser: a bijective 64-bit hash."""
    z = (z ^ (z >> np.uint64(30))) * M1
    z = (z ^ (z >> np.uint64(27))) * M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def next_u64(rng: np.ndarray, b: int) -> np.uint64:
    """Advance generator ``rng[b]`` and return 64 random bits."""
    z = rng[b] + GOLDEN
    rng[b] = z
    return mix(z)


@njit(cache=True, inline="always")
def randint(rng: np.ndarray, b: int, n: int) -> int:
    """Uniform integer in ``[0, n)`` from generator ``rng[b]`` (n < 2**32)."""
    # Multiply-shift on the top 32 bits: unbiased enough (n << 2**32) and cheap.
    # np.int64, not int(): numba keeps int() of a uint64 unsigned, and unsigned
    # mixed with signed integers promotes to float64.
    return np.int64(((next_u64(rng, b) >> np.uint64(32)) * np.uint64(n)) >> np.uint64(32))


@njit(cache=True, inline="always")
def uniform01(rng: np.ndarray, b: int) -> float:
    """Uniform float in [0, 1) from generator ``rng[b]`` (53 random bits)."""
    return (next_u64(rng, b) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def seed_worlds(seed: int, n_worlds: int, offset: int) -> np.ndarray:
    """Generator states for worlds ``offset .. offset + n_worlds - 1`` of ``seed``.

    World ``b``'s state depends only on ``(seed, b)``, never on the batch size,
    so world 0 of a batch and a single-world env with the same seed agree.
    """
    out = np.empty(n_worlds, dtype=np.uint64)
    s = mix(np.uint64(seed) + GOLDEN)
    for i in range(n_worlds):
        out[i] = mix(s ^ mix(np.uint64(offset + i) * GOLDEN + M2))
    return out


@njit(cache=True)
def seed_runs(seeds: np.ndarray, n_worlds: int, offset: int) -> np.ndarray:
    """``seed_worlds(seeds[r], n_worlds, offset)`` for every seed ``r``: (R, n_worlds)."""
    out = np.empty((seeds.shape[0], n_worlds), np.uint64)
    for r in range(seeds.shape[0]):
        out[r] = seed_worlds(seeds[r], n_worlds, offset)
    return out


def mix_array(z: np.ndarray) -> np.ndarray:
    """:func:`mix` on a numpy ``uint64`` array (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * M1
        z = (z ^ (z >> np.uint64(27))) * M2
        return z ^ (z >> np.uint64(31))
