"""The world's schema: the one list of the arrays that make up B pursuit worlds.

Everything that holds or checks a world is built from :data:`FIELDS`:

- :class:`~pursuit_env.core.WorldState`, the record the env and the user hold
  (a dataclass with one array per field);
- :func:`new_arrays`, a fresh episode's arrays (``BatchedPursuit.start``);
- :func:`~pursuit_env.validate.check_fields`, the dtype and shape checks;
- :class:`World`, the bundle the compiled kernels take (:func:`view` of a record,
  the grid as flat rows of cells), and :func:`new_world`, a compiled allocator of
  one (the GA's per-thread scratch world).

A new state field is one line here (and the kernel code that reads it).
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any, NamedTuple

import numpy as np
from numba import njit


class Field(NamedTuple):
    """One array of the world state.

    Attributes:
        name: the attribute, on the record and on the kernels' bundle alike.
        dtype: its numpy dtype.
        shape: its shape in the symbols ``B`` (worlds), ``N`` (predators), ``M``
            (prey), ``H``, ``W`` (grid rows, columns) and integer literals.
        fill: the value of a fresh episode (before placement).
        doc: what it holds.
    """

    name: str
    dtype: type
    shape: tuple[str | int, ...]
    fill: Any
    doc: str


#: The world state, field by field: the single list of what a world holds.
FIELDS: tuple[Field, ...] = (
    Field("predators", np.int64, ("B", "N", 2), 0, "predator cells ``(row, col)``"),
    Field("prey", np.int64, ("B", "M", 2), 0, "prey cells ``(row, col)``"),
    Field("grid", np.int8, ("B", "H", "W"), 0,
          "occupancy: 0 empty, 1 predator, 2 prey (the kernels see (B, H*W) rows)"),
    Field("t", np.int64, ("B",), 0, "steps taken since the episode began"),
    Field("rng", np.uint64, ("B",), 0, "SplitMix64 state of each world's generator"),
    Field("encircled", np.bool_, ("B", "M"), False, "each prey's status after the last step"),
    Field("team_reward", np.float64, ("B",), 0.0, "sum of all predators' rewards this episode"),
    Field("captured_steps", np.int64, ("B",), 0, "steps at which some prey was encircled"),
    Field("capture_events", np.int64, ("B",), 0, "times a prey went from free to encircled"),
    Field("first_capture", np.int64, ("B",), -1, "step of the first capture, -1 if none yet"),
    Field("prey_memory", np.int64, ("B", "M"), -1,
          "a register each prey's policy may keep between steps (``linear``: its heading; "
          "else -1)"),
)

NAMES: tuple[str, ...] = tuple(f.name for f in FIELDS)


def shape_of(field: Field, b: int, n: int, m: int, h: int, w: int) -> tuple[int, ...]:
    """``field``'s shape for B worlds of N predators, M prey on an H x W grid."""
    sizes = {"B": b, "N": n, "M": m, "H": h, "W": w}
    return tuple(sizes[s] if isinstance(s, str) else s for s in field.shape)


def new_arrays(b: int, n: int, m: int, h: int, w: int) -> dict[str, np.ndarray]:
    """Every field of B fresh worlds, filled with its :attr:`Field.fill`."""
    return {f.name: np.full(shape_of(f, b, n, m, h, w), f.fill, f.dtype) for f in FIELDS}


def field_docs() -> str:
    """The fields as a docstring's ``Attributes:`` entries."""
    return "\n".join(f"        {f.name}: ({', '.join(map(str, f.shape))}) {np.dtype(f.dtype).name}, "
                     f"{f.doc}." for f in FIELDS)


World = namedtuple("World", NAMES)
World.__doc__ = ("B worlds' state as the kernels see it (views of a record, never copies; "
                 "the grid as (B, H*W) rows of cells).\n\n    Attributes:\n" + field_docs())


def view(state: Any) -> World:
    """The :class:`World` bundle of a :class:`~pursuit_env.core.WorldState` (views)."""
    return World(*(getattr(state, name) for name in NAMES))._replace(
        grid=state.grid.reshape(state.grid.shape[0], -1))


def _allocator_source() -> str:
    """The source of :func:`new_world`: one ``np.full`` per field (generated from
    :data:`FIELDS`, since a compiled function builds a tuple of arrays field by field)."""
    sizes = {"B": "b", "N": "n", "M": "m"}
    parts = []
    for f in FIELDS:
        dims = [sizes.get(s, s) if isinstance(s, str) else str(s) for s in f.shape]
        if f.name == "grid":
            dims = ["b", "hw"]
        parts.append(f"np.full(({', '.join(dims)},), {f.fill!r}, np.{np.dtype(f.dtype).name})")
    return "def new_world(b, n, m, hw):\n    return World(" + ", ".join(parts) + ")\n"


def _compile_allocator():  # noqa: ANN202
    scope: dict[str, Any] = {"np": np, "World": World}
    exec(_allocator_source(), scope)  # noqa: S102 - source built above from FIELDS alone
    fn = scope["new_world"]
    fn.__doc__ = "A fresh :class:`World` of ``b`` worlds, ``n`` predators, ``m`` prey, ``hw`` cells."
    return njit(fn)


#: ``new_world(b, n, m, hw)``: a fresh :class:`World` (compiled; callable from kernels).
new_world = _compile_allocator()
