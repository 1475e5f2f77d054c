"""The schemas of the files an evolution reads back: ``config.json``, ``checkpoint.npz``,
``summary.json`` and a sweep's ``sweep.json``; and the one reader of a run folder's
saved configuration (:func:`saved_config`), which ``pursuit evolve --resume`` asks once.

Each reader here validates the whole file field by field (:mod:`pursuit_common.schema`)
before any of it is used, and raises one ``ValueError`` naming the file and the
first bad field. Value ranges of the configuration stay in the dataclasses that
own them (``EvolveConfig``, ``Operators``, ``NetworkSpec``, ``PursuitConfig``);
the schema adds the structure and the types (an object where an object
belongs, ``true``/``false`` for a flag). A checkpoint is checked against the
run it is resumed into: every key present with the dtype and shape that run
implies, finite values, the generator states of the right length, and each
selection method's own state (``Selection.state_schema`` / ``check_state``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from evolution import curriculum
from evolution.config import EvolveConfig
from pursuit_common import options, stages
from pursuit_common import schema as S

#: A run folder's saved configuration and its checkpoint (``evolution.runfolder`` names
#: them too: that module stays importable without this one's dependencies).
CONFIG_FILE, CHECKPOINT_FILE = "config.json", "checkpoint.npz"
#: The per-generation metrics of a run (``metrics.csv``'s columns after the generation,
#: and a checkpoint's ``metrics`` array), in order.
METRIC_COLUMNS = ("team_reward", "captured_steps", "capture_events", "best_fitness",
                  "mean_fitness", "capture_rate")
#: Largest magnitude of a fitness or metric value (rewards of at most 1e6 a step, 1e6
#: steps, 10,000 robots give well below it).
MAX_SCORE = 1e18

# A stage object: the GA's stage keys (``game`` an object, also under its older name).
_STAGE = S.Obj({k: S.Obj({}, extra=S.Any_()) if stages.ALIASES.get(k, k) == "game" else S.Any_()
                for k in (*curriculum.STAGE_KEYS, *stages.ALIASES)})


def config_schema(config: type) -> S.Obj:
    """``config.json`` (and the copy inside a checkpoint) of config dataclass ``config``:
    structure and types, generated from its fields (:func:`pursuit_common.options.schema`),
    ``stages`` a list of stage objects; the ranges are the dataclasses' own checks, run
    by :func:`evolve_config`."""
    return options.schema(config, {"stages": S.List(_STAGE, 0, 1000)})


_STAT = S.Obj({"mean": S.Num(), "ci_low": S.Num(), "ci_high": S.Num()}, ("mean",),
              extra=S.Any_())
#: ``summary.json`` of a finished run: the fields other commands read back.
SUMMARY = S.Obj({
    "held_out": S.Obj({"episodes": S.Int(0), "team_reward": _STAT, "captured": _STAT},
                      extra=S.Any_()),
    "generations": S.Int(0), "episodes": S.Int(0), "env_steps": S.Int(0),
    "agent_steps": S.Int(0), "wall_seconds": S.Num(0), "wall_seconds_this_session": S.Num(0),
    "stages": S.List(S.Obj({}, extra=S.Any_())), "restarts": S.Obj({}, extra=S.Any_()),
    "method": S.Obj({}, extra=S.Any_()),
}, extra=S.Any_())


def evolve_config(d: Any, what: str) -> EvolveConfig:
    """An ``EvolveConfig`` from the dict ``d`` read from ``what``, validated (one-line errors)."""
    d = S.check(d, config_schema(EvolveConfig), what)
    try:
        return EvolveConfig.from_dict(d)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{what}: {exc}") from None


def read_config(path: Path) -> EvolveConfig:
    """The ``EvolveConfig`` in ``config.json`` at ``path``."""
    return evolve_config(S.read_json(path, kind=dict), str(path))


def saved_config(out: Path) -> EvolveConfig:
    """The configuration saved in run folder ``out``, read once and checked:
    ``config.json``, else (lost or not JSON) the copy inside ``checkpoint.npz``.

    One-line ``ValueError`` when there is none, or when ``config.json`` is readable but
    holds unknown or out-of-range values: someone edited it, and it is refused by name
    rather than silently replaced from the checkpoint.
    """
    path, checkpoint = out / CONFIG_FILE, out / CHECKPOINT_FILE
    if not (path.is_file() or checkpoint.is_file()):
        raise ValueError(f"--resume {out}: no {CONFIG_FILE} there, nothing to resume")
    lost = None
    try:
        data = S.read_json(path, kind=dict)
    except ValueError as exc:  # lost or not JSON at all: the checkpoint holds a copy
        lost = f"{exc}; start a new --out (the folder's other files are left as they are)"
        try:
            data = S.json_entry(S.read_npz(checkpoint), "config", f"checkpoint {checkpoint}")
        except ValueError:  # missing or damaged too: no recovery from it
            raise ValueError(lost) from None
    try:
        return evolve_config(data, str(path) if lost is None else f"checkpoint {checkpoint}")
    except ValueError as exc:
        raise ValueError(lost or f"{exc}; fix or remove {CONFIG_FILE} (a removed one is rebuilt "
                         f"from {CHECKPOINT_FILE})") from None


def read_summary(path: Path) -> dict[str, Any]:
    """``summary.json`` at ``path``, validated."""
    return S.check(S.read_json(path, kind=dict), SUMMARY, str(path))


def checkpoint_config(data: dict[str, np.ndarray], where: str) -> EvolveConfig:
    """The ``EvolveConfig`` stored in a checkpoint's ``config`` entry."""
    return evolve_config(S.json_entry(data, "config", where), f"{where}: config")


def checkpoint_schema(evo: Any, generation: int) -> dict[str, S.Spec]:
    """The arrays a checkpoint of ``evo`` (an ``Evolution``) at ``generation`` holds."""
    r, p, length = evo.state.population.shape
    return {
        "version": S.Array("int64", ()),
        "run_seeds": S.Array("int64", (r,), low=0),  # a sweep's run seeds are 63-bit
        "population": S.Array("uint8", (r, p, length), low=0, high=1),
        "fitness": S.Array("float64", (r, p), nan_ok=True, low=-MAX_SCORE, high=MAX_SCORE),
        "rng": S.Array("uint64", (r,)),
        "generation": S.Array("int64", ()),
        "metrics": S.Array("float32", (r, generation, len(METRIC_COLUMNS)), low=-MAX_SCORE,
                           high=MAX_SCORE),
        "cost": S.Array("int64", (generation, 2), low=0, high=2**62),
    }


def check_checkpoint(data: dict[str, np.ndarray], evo: Any, where: str, prefix: str) -> int:
    """Validate every entry of checkpoint ``data`` for ``evo``; returns its generation.

    ``prefix``: the key prefix of the method's own state (``GAState.extra``).
    """
    gen = data.get("generation")
    if gen is None:
        raise ValueError(f"{where} is missing 'generation'")
    S.check(gen, S.Array("int64", ()), f"{where}: generation")
    g = int(gen)
    if not 0 <= g <= evo.config.generations:
        raise ValueError(f"{where} is at generation {g}, outside 0..{evo.config.generations} "
                         "(the generations asked for)")
    schema = checkpoint_schema(evo, g)
    for key, spec in schema.items():
        if key not in data:
            raise ValueError(f"{where} is missing {key!r}")
        S.check(data[key], spec, f"{where}: {key}")
    own = {k[len(prefix):]: v for k, v in data.items() if k.startswith(prefix)}
    unknown = sorted(set(data) - set(schema) - {"config"} - {prefix + k for k in own})
    if unknown:
        raise ValueError(f"{where} has unknown entries {unknown}")
    method_schema = evo.selection.state_schema(evo.state.population.shape[0])
    if own or g > 0 and method_schema:
        for key, spec in method_schema.items():
            if key not in own:
                raise ValueError(f"{where} is missing {prefix + key!r} (method "
                                 f"{evo.config.method!r}'s state)")
            S.check(own[key], spec, f"{where}: {prefix + key}")
        extra = sorted(set(own) - set(method_schema))
        if extra:
            raise ValueError(f"{where} has entries {[prefix + k for k in extra]} that method "
                             f"{evo.config.method!r} does not keep")
    finite = evo.selection.finite_fitness_slots(g)
    if finite is not None and not np.isfinite(data["fitness"][:, finite]).all():
        raise ValueError(f"{where}: fitness holds NaN where method {evo.config.method!r} "
                         "always has a value")
    try:
        evo.selection.check_state(own, g)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return g


def read_sweep_manifest(path: Path) -> dict[str, Any]:
    """A sweep's ``sweep.json``: a JSON object of its settings (``base``: an evolve config)."""
    d = S.read_json(path, kind=dict)
    S.check(d, S.Obj({"base": S.Obj({}, extra=S.Any_())}, extra=S.Any_()), str(path))
    return d
