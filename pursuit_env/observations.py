"""Observation modes: what a predator's input vector holds. The one place that defines them.

``PursuitConfig(observation=...)`` picks a mode by name from :data:`OBSERVATIONS`;
each :class:`Observation` says how the vector is laid out, and every reader asks
it (the config's ``obs_dim``, the GA's folding of duplicated inputs, the policies'
:func:`sensor_index`) instead of testing the mode's name.

==============  ============================================================
``"paper32"``   the 8R sensor bits, then an exact copy (the paper's 32 inputs
                at sensor range 2) -- the default
``"sensors16"`` the 8R sensor bits alone
==============  ============================================================

Sensor bits (:func:`sense_bits`, :func:`sense_code`): for a sensor range R,
bit ``d * R + k - 1`` is "a predator ``k`` cells away in direction ``d``"
(left, right, up, down), bit ``4R + d * R + k - 1`` the same for prey;
:func:`sensor_bit` names a bit, :func:`sensor_index` finds it in a mode's vector.

To add a mode: an entry in :data:`OBSERVATIONS` (the next code, how many copies
of the sensor block, where the block starts, how many entries follow it). A mode
with inputs of its own (before ``sensor_start`` or the ``extra`` after the
copies) writes them in a branch
of :func:`observe_world_general` on ``rules.observation``: every entry of the vector must
be written, the buffer is not cleared.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
from numba import njit

from pursuit_env.geometry import cell_of


class Layout(Protocol):
    """What :func:`sensor_index` reads of a game (a ``PursuitConfig``); a protocol, so
    that this module, which the config imports, does not import it back."""

    sensor_range: int
    observation: str


class Observation(NamedTuple):
    """One observation mode.

    Attributes:
        code: what the kernels dispatch on (``Rules.observation``).
        copies: the 8R sensor bits are written this many times back to back.
        sensor_start: index of the first sensor bit in the vector.
        doc: one line for the tables.
        extra: entries after the copies (written, with any before ``sensor_start``, by
            the mode's branch of :func:`observe_world_general`).
    """

    code: int
    copies: int
    sensor_start: int
    doc: str
    extra: int = 0

    @property
    def duplicated(self) -> bool:
        """The vector repeats the sensor block exactly (a network may fold the copy's
        inputs onto the original bits: ``evolution.network.decode(fold_copy=...)``)."""
        return self.copies > 1

    def dim(self, n_sensor_bits: int) -> int:
        """Length of the vector for ``n_sensor_bits`` sensor bits."""
        return self.sensor_start + n_sensor_bits * self.copies + self.extra

    @property
    def fast(self) -> bool:
        """The block at 0, once or twice, nothing else: the kernels' fast observe loop."""
        return self.sensor_start == 0 and self.copies <= 2 and self.extra == 0


#: Name -> :class:`Observation` of every observation mode.
OBSERVATIONS: dict[str, Observation] = {
    "paper32": Observation(0, 2, 0, "the sensor bits, then an exact copy (the paper's 32 inputs)"),
    "sensors16": Observation(1, 1, 0, "the sensor bits alone"),
}


def sensor_bit(kind: str, direction: int, k: int, sensor_range: int) -> int:
    """Index of one sensor bit: ``kind`` ``"predator"`` or ``"prey"``, ``direction``
    0..3 (left, right, up, down), distance ``k`` in 1..R."""
    if kind not in ("predator", "prey") or not 0 <= direction < 4 or not 1 <= k <= sensor_range:
        raise ValueError(f"sensor_bit: kind predator/prey, direction 0..3, k 1..{sensor_range}")
    return (4 * sensor_range if kind == "prey" else 0) + direction * sensor_range + k - 1


def sensor_index(config: Layout) -> np.ndarray:
    """Where each sensor bit sits in a predator's observation vector, (2, 4, R) int64:
    ``[kind][direction][k - 1]``, kind 0 predator, 1 prey. Policies that read
    observations (the scripted teams) look bits up here instead of assuming a layout."""
    r = config.sensor_range
    start = OBSERVATIONS[config.observation].sensor_start
    idx = np.empty((2, 4, r), np.int64)
    for kind, name in enumerate(("predator", "prey")):
        for d in range(4):
            for k in range(1, r + 1):
                idx[kind, d, k - 1] = start + sensor_bit(name, d, k, r)
    return idx


@njit(cache=True, inline="always")
def sense_bits(g, b, x, ray, out, i, copies, start):  # noqa: ANN001, ANN201
    """Write the ``8 * R`` sensor bits of a robot on flat cell ``x`` into ``out[b, i]``.

    ``out`` is the (B, N, D) observation array. The block is written ``copies``
    times back to back from index ``start`` (2 from 0: the paper's 32 inputs).
    Indexes ``out`` directly: a per-robot array view costs a reference count
    update each.
    """
    nr = ray.shape[1]
    for j in range(nr):
        v = g[b, ray[x, j]]
        # Cell codes 0 / 1 / 2: bit 0 is "predator", bit 1 is "prey".
        out[b, i, start + j] = v & 1
        out[b, i, start + j + nr] = v >> 1
    for c in range(1, copies):
        for j in range(2 * nr):
            out[b, i, start + c * 2 * nr + j] = out[b, i, start + j]


@njit(cache=True, inline="always")
def _sense_first(g, b, x, ray, out, i, dup):  # noqa: ANN001, ANN202
    """:func:`sense_bits` for a block at 0 written once or twice (the registered modes):
    fixed offsets, which LLVM turns into a vectorised copy."""
    nr = ray.shape[1]
    for j in range(nr):
        v = g[b, ray[x, j]]
        out[b, i, j] = v & 1
        out[b, i, j + nr] = v >> 1
    if dup:
        for j in range(2 * nr):
            out[b, i, 2 * nr + j] = out[b, i, j]


@njit(cache=True, inline="always")
def sense_code(g, b, x, ray):  # noqa: ANN001, ANN201
    """The ``8 * R`` sensor bits of a robot on flat cell ``x`` packed into an int.

    Bit ``i`` of the result is sensor bit ``i`` of :func:`sense_bits`.
    """
    nr = ray.shape[1]
    code = 0
    ux = np.uint64(x)  # cells are never negative: unsigned indices need no wrap-around code
    for j in range(nr):
        # Branch-free: the cells a robot sees are unpredictable.
        v = np.int64(g[b, np.uint64(ray[ux, j])])
        code |= ((v & 1) << j) | ((v >> 1) << (nr + j))
    return code


@njit(cache=True, inline="always")
def code_of_obs(obs, b, i, where):  # noqa: ANN001, ANN201
    """The packed sensor code of ``obs[b, i]``: bit ``k`` set when entry ``where[k]`` is
    > 0.5, ``where`` the flat :func:`sensor_index` (``sensor_index(config).reshape(-1)``).
    The inverse of :func:`sense_bits`, for policies that are handed observations."""
    code = 0
    for k in range(where.shape[0]):
        if obs[b, i, where[k]] > 0.5:
            code |= 1 << k
    return code


@njit(cache=True, inline="always")
def observe_world(b, w, rules, out):  # noqa: ANN001, ANN201
    """Observations of world ``b``'s predators into ``out[b]`` (N, D), for a layout with
    ``rules.obs_fast`` (the sensor block at 0, once or twice: fixed offsets, which
    LLVM turns into a vectorised copy)."""
    dup = rules.obs_copies == 2
    for i in range(w.predators.shape[1]):
        _sense_first(w.grid, b, cell_of(w.predators, b, i, rules.width), rules.ray, out, i, dup)


@njit(cache=True, inline="always")
def observe_world_general(b, w, rules, out):  # noqa: ANN001, ANN201
    """:func:`observe_world` for any layout (kept apart: inlined beside the common one,
    it makes every observe ~12% slower)."""
    for i in range(w.predators.shape[1]):
        sense_bits(w.grid, b, cell_of(w.predators, b, i, rules.width), rules.ray, out, i,
                   rules.obs_copies, rules.obs_start)
