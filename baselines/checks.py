"""The SB3 settings (``pursuit baseline train ppo|dqn --set KEY=VALUE``), declared once.

Each hyper-parameter is a field of :class:`PPOSettings` or :class:`DQNSettings`,
declared with :func:`pursuit_common.options.option`: its default (the
:data:`DEFAULTS` the trainer starts from, and the sidecar's ``hyperparameters``)
and its range. A field that is not one of the trainer's own (``_NOT_SB3`` in
:mod:`baselines.sb3_agents`) goes to the SB3 model's constructor as is, so a new
SB3 setting is one declaration here.

The saved form of the settings (a model's ``model.json``, :func:`sidecar_schema`) is
generated from the same declarations.

Stable-Baselines3 checks some values with ``assert`` deep inside a model's
constructor (a traceback after the folder is made) and accepts others that make
no sense. Each override is checked here against its declared type and range, with
a one-line error naming it, before anything is written (:func:`check_overrides`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pursuit_common import options
from pursuit_common import schema as S
from pursuit_common.options import option
from pursuit_env.config import PursuitConfig

_LR = (1e-12, 10.0)
_UNIT = (0.0, 1.0)
_ENT = (0.0, 1e3)


def _layers() -> list[int]:
    return [64, 64]


@dataclass(frozen=True)
class PPOSettings:
    """PPO's hyper-parameters (``n_worlds`` is the number of parallel worlds)."""

    n_worlds: int = option(32, bound=(1, 100_000), help="parallel worlds (32 x 20 = 640 slots)")
    n_steps: int = option(40, bound=(1, 10_000_000),
                          help="steps per rollout: two 20-step episodes, 25,600 samples")
    batch_size: int = option(1280, bound=(2, 10_000_000))
    n_epochs: int = option(1, bound=(1, 10_000),
                           help="1, 2 and 4 epochs all plateau at the same reward (3M steps)")
    learning_rate: float = option(3e-4, real=_LR)
    gamma: float = option(0.95, real=_UNIT)
    gae_lambda: float = option(0.95, real=_UNIT)
    ent_coef: float = option(0.01, real=_ENT)
    ent_coef_end: float | None = option(0.0, real=_ENT, nullable=True,
                                        help="linear to this value over the run (None: constant)")
    learning_rate_end: float | None = option(None, real=_LR, nullable=True)
    net_arch: list[int] = option(default_factory=_layers, help="hidden layer sizes")
    policy_inputs: str = option("all", help="or 'sensors16': the policy reads the 16 bits, "
                                            "not the copy")
    warm_start: str = option("greedy", help="imitate this scripted team before PPO "
                                            "('none': from scratch)")
    warm_start_episodes: int = option(2000, bound=(1, 10_000_000))


@dataclass(frozen=True)
class DQNSettings:
    """DQN's hyper-parameters (``n_worlds`` is the number of parallel worlds)."""

    n_worlds: int = option(4, bound=(1, 100_000), help="parallel worlds (4 x 20 = 80 slots)")
    buffer_size: int = option(200_000, bound=(1, 100_000_000))
    learning_starts: int = option(4_000, bound=(0, 1_000_000_000))
    batch_size: int = option(256, bound=(2, 10_000_000))
    train_freq: int = option(1, bound=(1, 1_000_000),
                             help="one gradient step per vector step (80 transitions)")
    gradient_steps: int = option(1, bound=(1, 1_000_000))
    target_update_interval: int = option(8_000, bound=(1, 1_000_000_000))
    exploration_fraction: float = option(0.3, real=_UNIT)
    exploration_final_eps: float = option(0.05, real=_UNIT)
    learning_rate: float = option(5e-4, real=_LR)
    gamma: float = option(0.95, real=_UNIT)
    net_arch: list[int] = option(default_factory=_layers, help="hidden layer sizes")


#: Algorithm -> its settings class.
SETTINGS: dict[str, type] = {"ppo": PPOSettings, "dqn": DQNSettings}
#: Default hyper-parameters of each algorithm, read from the declarations.
DEFAULTS: dict[str, dict[str, Any]] = {algo: options.defaults(cls) for algo, cls in SETTINGS.items()}


def sidecar_schema(algo: str | None = None) -> S.Obj:
    """A saved model's ``model.json``: the fields the loaders read, typed (other keys are
    kept as they are). Its ``config`` (the game) and, for ``algo``, its
    ``hyperparameters`` are generated from their declarations (``PursuitConfig``, the
    settings class: :func:`pursuit_common.options.schema`); without ``algo`` the
    hyper-parameters are any object (an unknown ``algo`` is refused by name)."""
    obj = S.Obj({}, extra=S.Any_())
    return S.Obj({"algo": S.Str(tuple(SETTINGS)), "config": options.schema(PursuitConfig),
                  "timesteps": S.Int(0), "agent_steps": S.Int(0), "env_steps": S.Int(0),
                  "wall_seconds": S.Num(0), "seed": S.Opt(S.Int(0)), "curriculum": S.List(obj),
                  "hyperparameters": options.schema(SETTINGS[algo]) if algo in SETTINGS else obj,
                  "stable_baselines3": S.Str()}, extra=S.Any_())


#: ``model.json`` of each algorithm (:func:`sidecar_schema`).
SIDECAR_SCHEMAS: dict[str | None, S.Obj] = {a: sidecar_schema(a) for a in (None, *SETTINGS)}


def _nullable(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.metadata["option"].nullable}


def check_overrides(algo: str, overrides: dict[str, Any]) -> None:
    """Raise ValueError naming the first override of ``algo`` with a bad type or value."""
    cls = SETTINGS.get(algo)
    ranges = options.bounds(cls) if cls is not None else {}
    nullable = _nullable(cls) if cls is not None else set()
    for key, value in overrides.items():
        if key == "net_arch":
            if not (isinstance(value, list) and value
                    and all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 65536
                            for x in value)):
                raise ValueError(f"net_arch must be a non-empty list of layer sizes in 1..65536, "
                                 f"got {value!r}")
            continue
        if key not in ranges or (value is None and key in nullable):
            continue  # unknown names are reported by sb3_agents.train with the allowed list
        low, high = ranges[key]
        integer = isinstance(high, int)
        ok_type = isinstance(value, int) if integer else isinstance(value, int | float)
        if isinstance(value, bool) or not ok_type or (not integer and not math.isfinite(value)) \
                or not low <= value <= high:
            what = "an integer" if integer else "a number"
            raise ValueError(f"{algo} option {key} must be {what} in [{low:g}, {high:g}], "
                             f"got {value!r}")
    if algo == "ppo":
        n_steps, n_worlds = overrides.get("n_steps"), overrides.get("n_worlds")
        if n_steps is not None and n_worlds is not None and n_steps * n_worlds < 2:
            raise ValueError("ppo needs n_steps x n_worlds x n_predators > 1")
