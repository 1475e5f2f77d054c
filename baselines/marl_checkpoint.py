"""The MARL trainers' ``checkpoint.pt``: written atomically, schema-checked before use.

A checkpoint holds everything a bit-identical resume needs: the run's config, the
iterations done, BenchMARL's experiment state (losses, replay buffer, collector),
the optimisers' state (which BenchMARL's own ``state_dict`` leaves out; the
trainer's callback adds it), the torch generator, the training worlds, the rows
of ``metrics.csv`` and the cost so far. It is read with ``weights_only=True``
(tensors and plain data only: nothing in it runs) and checked field by field by
:func:`check_checkpoint` before any of it reaches BenchMARL or the env: a wrong
type, an empty state, a non-finite weight, an iteration beyond the run's budget
or a world off the grid is one line naming the field.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path
from typing import Any

from pursuit_common.atomic import atomic_write

FORMAT = "pursuit-marl-checkpoint"
CHECKPOINT = "checkpoint.pt"
#: Keys of BenchMARL's experiment state a resume needs (``loss_<group>`` and
#: ``buffer_<group>`` per group as well).
EXPERIMENT_KEYS = ("state", "collector")
COST_KEYS = ("wall_seconds", "cpu_seconds")


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from (one line: which field and why)."""


def world_tensors(world: Any) -> dict[str, Any]:
    """The world's arrays as tensors (``uint64`` generators viewed as ``int64``: torch has none)."""
    import torch

    out = {}
    for f in dataclasses.fields(world):
        a = getattr(world, f.name)
        out[f.name] = torch.from_numpy(a.view("int64" if a.dtype.name == "uint64" else a.dtype).copy())
    return out


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` (see the module docstring) to ``path`` atomically."""
    import torch

    buf = io.BytesIO()
    torch.save({"format": FORMAT, **state}, buf)
    atomic_write(path, "wb", lambda f: f.write(buf.getvalue()))


def load_checkpoint(path: Path, total: int, groups: tuple[str, ...] = ("agents",)) -> dict[str, Any]:
    """The checked checkpoint at ``path`` of a run of ``total`` iterations."""
    import torch

    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - damaged or foreign file: one line
        raise CheckpointError(f"{path}: not a readable MARL checkpoint ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0][:200] if str(exc) else ''})") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a MARL checkpoint of this toolkit")
    try:
        check_checkpoint(ck, total, groups)
    except CheckpointError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    return ck


def _fail(msg: str) -> None:
    raise CheckpointError(msg)


def _finite_tensors(obj: Any, where: str, depth: int = 0) -> None:
    """Every floating tensor inside ``obj`` (dicts, lists) finite."""
    import torch

    if depth > 32:
        _fail(f"{where} nests deeper than 32 levels")
    if isinstance(obj, torch.Tensor):
        if obj.is_floating_point() and obj.numel() and not bool(torch.isfinite(obj).all()):
            _fail(f"{where} holds non-finite values")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _finite_tensors(v, f"{where}.{k}", depth + 1)
    elif isinstance(obj, list | tuple):
        for k, v in enumerate(obj):
            _finite_tensors(v, f"{where}[{k}]", depth + 1)
    elif isinstance(obj, float) and not math.isfinite(obj):
        _fail(f"{where} is not finite")


def check_checkpoint(ck: dict[str, Any], total: int, groups: tuple[str, ...]) -> None:
    """Field-by-field schema of a checkpoint dict; raises :class:`CheckpointError`."""
    import torch

    for key, kind in (("config", dict), ("iteration", int), ("experiment", dict),
                      ("optimizers", dict), ("rows", list), ("cost", dict), ("world", dict),
                      ("torch_rng", torch.Tensor)):
        v = ck.get(key)
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            _fail(f"checkpoint field {key!r} must be a {kind.__name__}, got {type(v).__name__}")
    it = ck["iteration"]
    if not 1 <= it <= total:
        _fail(f"checkpoint iteration must be in 1..{total} (the run's iterations), got {it}")
    rng, want = ck["torch_rng"], torch.get_rng_state()
    if rng.dtype != want.dtype or tuple(rng.shape) != tuple(want.shape):
        _fail(f"checkpoint torch_rng must be a {want.dtype} tensor of shape {tuple(want.shape)}, "
              f"got {rng.dtype} {tuple(rng.shape)}")
    exp = ck["experiment"]
    need = [*EXPERIMENT_KEYS, *(f"loss_{g}" for g in groups), *(f"buffer_{g}" for g in groups)]
    missing = [k for k in need if k not in exp]
    if missing:
        _fail(f"checkpoint experiment state lacks {missing}")
    for g in groups:
        if not isinstance(exp[f"loss_{g}"], dict) or not exp[f"loss_{g}"]:
            _fail(f"checkpoint experiment loss_{g} must be a non-empty dict of weights")
        opts = ck["optimizers"].get(g)
        if not isinstance(opts, dict) or not opts or not all(
                isinstance(o, dict) and isinstance(o.get("state"), dict)
                and isinstance(o.get("param_groups"), list) for o in opts.values()):
            _fail(f"checkpoint optimizers[{g!r}] must hold each optimiser's state "
                  "(state and param_groups)")
    st = exp["state"]
    if not isinstance(st, dict) or st.get("n_iters_performed") != it:
        _fail(f"checkpoint experiment state must record n_iters_performed = iteration ({it})")
    for g in groups:
        _finite_tensors(exp[f"loss_{g}"], f"experiment.loss_{g}")
        _finite_tensors(ck["optimizers"][g], f"optimizers.{g}")
    cost = ck["cost"]
    for k in COST_KEYS:
        v = cost.get(k)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            _fail(f"checkpoint cost {k!r} must be a finite number >= 0, got {v!r}")
    if len(ck["rows"]) != it or not all(isinstance(r, dict) for r in ck["rows"]):
        _fail(f"checkpoint rows must be {it} dicts (one per iteration)")
    for name, t in ck["world"].items():
        if not isinstance(t, torch.Tensor):
            _fail(f"checkpoint world field {name!r} must be a tensor")


def restore_world(env: Any, saved: dict[str, Any]) -> None:
    """Hand the saved training worlds to ``env`` (a :class:`PursuitTorchEnv`), checked
    against its game first: shapes, dtypes and every robot on the grid."""
    import numpy as np

    from pursuit_env.core import WorldState
    from pursuit_env.validate import check_state

    arrays = {}
    for f in dataclasses.fields(WorldState):
        want = getattr(env.world, f.name)
        a = saved.get(f.name)
        if a is None or tuple(a.shape) != want.shape:
            _fail(f"checkpoint world field {f.name!r} is missing or has the wrong shape")
        a = a.numpy()
        arrays[f.name] = a.view(np.uint64) if want.dtype == np.uint64 else a.astype(want.dtype)
    world = WorldState(**arrays)
    try:
        check_state(world, env.config)
    except ValueError as exc:
        _fail(f"checkpoint world: {exc}")
    env.hold(world)


__all__ = ["CHECKPOINT", "CheckpointError", "check_checkpoint", "load_checkpoint",
           "restore_world", "save_checkpoint", "world_tensors"]
