"""Checks at the Python boundary of the compiled kernels.

The kernels index arrays without bounds checks (that is what makes them fast),
so every array that reaches them from outside is checked here first: its
shape against the game's configuration, its dtype, its memory layout, and the
cells it names against the grid. A bad input raises :class:`ValueError` naming
the field; it never reaches a kernel, so it can neither crash the process nor
be scored as if it were a valid world.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from pursuit_env.config import PursuitConfig
from pursuit_env.world import FIELDS, shape_of

#: Largest seed accepted (seeds are 63-bit: a larger one would wrap round to another).
MAX_SEED = 2**63 - 1

def check_seed(seed: Any, name: str = "seed") -> int:
    """A seed as an int in ``0..2**63 - 1``; anything else is a ValueError naming ``name``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed <= MAX_SEED:
        none = " or None" if name == "seed" else ""
        raise ValueError(f"{name} must be a non-negative integer{none} below 2**63, got {seed!r}")
    return int(seed)


def check_array(name: str, arr: Any, dtype: type, shape: tuple[int, ...]) -> None:
    """``arr`` must be a C-contiguous, writeable ndarray of exactly ``dtype`` and ``shape``."""
    if not isinstance(arr, np.ndarray):
        raise ValueError(f"{name} must be a numpy array, got {type(arr).__name__}")
    if arr.dtype != np.dtype(dtype):
        raise ValueError(f"{name} must have dtype {np.dtype(dtype)}, got {arr.dtype}")
    if arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {arr.shape}")
    if not arr.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous (np.ascontiguousarray)")
    if not arr.flags.writeable:
        raise ValueError(f"{name} must be writeable")


def check_out(out: Any, shape: tuple[int, ...]) -> None:
    """An ``observe(out=...)`` buffer: float32, C-contiguous, writeable, of ``shape``."""
    check_array("out", out, np.float32, shape)


def check_fields(state: Any, config: PursuitConfig) -> int:
    """Every array of ``state`` of the dtype, shape and layout ``config``'s game needs;
    returns the number of worlds B."""
    fields = [f.name for f in FIELDS if not hasattr(state, f.name)]
    if fields:
        raise ValueError(f"state must be a WorldState, missing {fields}")
    pred = state.predators
    if not isinstance(pred, np.ndarray) or pred.ndim != 3 or pred.shape[0] < 1:
        raise ValueError("state.predators must be a (B, N, 2) array with B >= 1")
    b, n, m = pred.shape[0], config.n_predators, config.n_prey
    h, w = config.shape
    for f in FIELDS:
        check_array(f"state.{f.name}", getattr(state, f.name), f.dtype, shape_of(f, b, n, m, h, w))
    return b


def check_state(state: Any, config: PursuitConfig, consistent: bool = False) -> None:
    """``state`` must be a world state of ``config``'s game.

    Always checked (cheap): every array's dtype, shape (same B everywhere, the
    game's N, M, H, W) and layout, every robot's cell on the grid, the clocks
    and the prey memory in range -- what the kernels need to stay in bounds.
    Unless ``consistent`` (the caller made the state itself), also that the
    grid marks exactly the robots' cells, one robot a cell.
    """
    b = check_fields(state, config)
    h, w = config.shape
    if consistent and _cells_in_range(state.predators.reshape(-1, 2), state.prey.reshape(-1, 2),
                                      state.t, h, w):
        code = 0  # the common case, checked branch-free; the loop below names an offender
    else:
        code, wb, i = _check_cells(state.predators, state.prey, state.grid,
                                   state.grid.reshape(b, -1).view(np.uint8), state.t,
                                   not consistent)
    if code == 1 or code == 2:
        name = "predators" if code == 1 else "prey"
        cell = getattr(state, name)[wb, i].tolist()
        raise ValueError(f"state.{name}[{wb}, {i}] = {cell} is outside the grid: "
                         f"rows 0..{h - 1}, cols 0..{w - 1}")
    if code == 3 or code == 4:
        name, mark = ("predators", 1) if code == 3 else ("prey", 2)
        raise ValueError(f"state.grid[{wb}] does not mark state.{name}[{wb}, {i}] with {mark}")
    if code == 5:
        raise ValueError(f"state.grid[{wb}] must hold exactly the robots' cells (0 empty, "
                         "1 predator, 2 prey), one robot a cell")
    if code == 6:
        raise ValueError(f"state.t[{wb}] must be >= 0")
    mem = state.prey_memory
    if mem.size and (mem.min() < -1 or mem.max() > 3):
        raise ValueError("state.prey_memory must hold -1 (none) or a direction 0..3")
    if config.prey_policy == "linear" and mem.size and mem.min() < 0:
        raise ValueError("state.prey_memory must hold each prey's heading 0..3 under "
                         "prey_policy='linear' (a state started by another prey policy)")


@njit(cache=True)
def _cells_in_range(pred, prey, t, h, w):  # noqa: ANN001, ANN202 - numba arrays
    """Every (row, col) of the (K, 2) position arrays on the grid, every clock >= 0: min / max
    reductions that LLVM vectorises, the fast path for states whose grid matches them."""
    lo, rmax, cmax = 0, 0, 0
    for x in (pred, prey):
        for j in range(x.shape[0]):
            r, c = x[j, 0], x[j, 1]
            lo = min(lo, min(r, c))
            rmax = max(rmax, r)
            cmax = max(cmax, c)
    for k in range(t.shape[0]):
        lo = min(lo, t[k])
    return lo >= 0 and rmax < h and cmax < w


@njit(cache=True)
def _check_cells(pred, prey, grid, flat, t, marks_too):  # noqa: ANN001, ANN202 - numba arrays
    """``(code, world, index)``: 0 all good; 1/2 a predator/prey off the grid; 3/4 its cell
    not marked; 5 the grid holds other marks; 6 a negative clock. ``flat`` is the grid as
    (B, H * W) uint8 (a negative int8 reads as > 2). Codes 3-5 only with ``marks_too``
    (a pass over every grid cell)."""
    b, h, w = grid.shape
    for k in range(b):
        if t[k] < 0:
            return 6, k, 0
        for kind in range(2):
            cells = pred if kind == 0 else prey
            for i in range(cells.shape[1]):
                r, c = cells[k, i, 0], cells[k, i, 1]
                if r < 0 or r >= h or c < 0 or c >= w:
                    return 1 + kind, k, i
                if marks_too and grid[k, r, c] != 1 + kind:
                    return 3 + kind, k, i
        if not marks_too:
            continue
        marks = 0
        top = 0
        for j in range(flat.shape[1]):  # branch-free: vectorised by LLVM
            v = flat[k, j]
            marks += v != 0
            top = max(top, v)
        if top > 2 or marks != pred.shape[1] + prey.shape[1]:
            return 5, k, 0
    return 0, 0, 0
