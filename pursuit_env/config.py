"""The one validated configuration of the pursuit game.

Every user-facing option of the environment lives in :class:`PursuitConfig`.
Bad values raise :class:`ValueError` naming the field and what is allowed.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from typing import Any

from pursuit_common import options
from pursuit_common.options import option
from pursuit_env.observations import OBSERVATIONS as _OBSERVATION_MODES
from pursuit_env.observations import Observation
from pursuit_env.prey import PREY_POLICIES as _PREY_CODES

MOVE_ORDERS = ("random", "index")
OBSERVATIONS = tuple(_OBSERVATION_MODES)
PREY_POLICIES = tuple(_PREY_CODES)
# The deprecated option ``prey_ties`` and the prey policy each of its values means.
PREY_TIES = {"priority": "paper", "random": "random_ties"}
#: Upper bounds checked before any memory is allocated: a side of the grid, an
#: episode's length, the number of robots, and the size of a reward weight (the
#: rewards are float32 and summed over robots and steps).
MAX_GRID_SIDE, MAX_CYCLES, MAX_ROBOTS, MAX_REWARD = 1000, 1_000_000, 10_000, 1e6


def _check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | _np_integer()) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be an integer <= {high}, got {value!r}")
    return int(value)


def _np_integer() -> type:
    import numpy as np

    return np.integer


def _check_real(name: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be a real number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PursuitConfig:
    """Rules of one pursuit game (``docs/rules.md`` states them in full).

    Attributes:
        grid_size: side of the square torus, or ``(H, W)``. Each side must be at
            least ``2 * max(sensor_range, prey_sensor_range) + 1`` so that no
            sensor ray wraps round onto the robot itself.
        n_predators: number of predator robots (the paper: 20).
        n_prey: number of prey (the paper: 1).
        sensor_range: how far a predator sees along each of the four lines.
        prey_sensor_range: how far a prey sees along each of the four lines.
        max_cycles: episode length in steps (the paper's "life time", 20).
        move_order: ``"random"`` (a fresh random predator order each step) or
            ``"index"`` (predator 0 first).
        observation: ``"paper32"`` (16 sensor bits then an exact copy, the
            paper's 32 inputs) or ``"sensors16"`` (the 16 bits alone).
        reward_adjacent: weight of f1 (adjacent to a prey).
        reward_eat: weight of f2 (chose EAT beside an encircled prey).
        end_on_capture: end the episode (terminated) at the first capture.
        prey_policy: how the prey moves, one of :data:`PREY_POLICIES`
            (``pursuit_env.prey``): ``"paper"`` (flee; ties left > right > up >
            down > stay), ``"random_ties"`` (flee; ties at random),
            ``"random_walk"``, ``"linear"``, ``"stationary"``.
        prey_ties: deprecated alias: ``"priority"`` means ``prey_policy="paper"``,
            ``"random"`` means ``"random_ties"``. Stored as ``None``.
    """

    # Each option declares every command's game flag (``pursuit_env.cli_args``) and
    # its range; the checks below read the ranges from here (``options.bounds``).
    grid_size: int | tuple[int, int] = option(10, bound=(1, MAX_GRID_SIDE),
                                              help="side of the torus (default {default})")
    n_predators: int = option(20, bound=(1, MAX_ROBOTS), help="robots (default {default})")
    n_prey: int = option(1, bound=(0, MAX_ROBOTS), help="prey (default {default})")
    sensor_range: int = option(2, bound=(1, MAX_GRID_SIDE),
                               help="predator sensor range (default {default})")
    prey_sensor_range: int = option(2, bound=(1, MAX_GRID_SIDE),
                                    help="prey sensor range (default {default})")
    max_cycles: int = option(20, bound=(1, MAX_CYCLES),
                             help="steps per episode, the life time (default {default})")
    move_order: str = option("random", choices=MOVE_ORDERS,
                             help="predator move order (default {default})")
    observation: str = option("paper32", choices=OBSERVATIONS,
                              help="input layout (default {default})")
    reward_adjacent: float = option(1.0, real=(-MAX_REWARD, MAX_REWARD),
                                    help="weight of f1 (default 1)")
    reward_eat: float = option(1.0, real=(-MAX_REWARD, MAX_REWARD), help="weight of f2 (default 1)")
    end_on_capture: bool = option(False, switch=True, help="end the episode at the first capture")
    prey_policy: str = option("paper", choices=PREY_POLICIES,
                              help="how the prey moves (default paper: flee, fixed tie priority)")
    prey_ties: str | None = option(None, choices=tuple(PREY_TIES),
                                   help="deprecated: priority = --prey-policy paper, "
                                        "random = random_ties")
    _shape: tuple[int, int] = field(init=False, repr=False, compare=False, default=(0, 0))

    def __new__(cls, *args: Any, **options: Any) -> PursuitConfig:
        """Reject an unknown keyword with a ValueError naming it and the allowed ones."""
        known = [f.name for f in dataclasses.fields(cls) if f.init]
        unknown = sorted(set(options) - set(known))
        if unknown or len(args) > len(known):
            what = unknown or [f"{len(args)} positional arguments"]
            raise ValueError(f"unknown option(s) {what}; allowed: {sorted(known)}")
        return super().__new__(cls)

    def __post_init__(self) -> None:
        gs = self.grid_size
        if isinstance(gs, list | tuple):
            if len(gs) != 2:
                raise ValueError(f"grid_size must be an int or a pair (H, W), got {gs!r}")
            h = _check_int("grid_size[0]", gs[0], *_RANGES["grid_size"])
            w = _check_int("grid_size[1]", gs[1], *_RANGES["grid_size"])
            object.__setattr__(self, "grid_size", (h, w))
        else:
            h = w = _check_int("grid_size", gs, *_RANGES["grid_size"])
            object.__setattr__(self, "grid_size", h)
        for name, (low, high) in _RANGES.items():
            if name != "grid_size" and isinstance(high, int):
                object.__setattr__(self, name, _check_int(name, getattr(self, name), low, high))
        reach = max(self.sensor_range, self.prey_sensor_range)
        if min(h, w) < 2 * reach + 1:
            raise ValueError(
                f"grid_size must be at least 2 * max(sensor_range, prey_sensor_range) + 1 = "
                f"{2 * reach + 1} on each side, got {(h, w)}"
            )
        if self.n_predators + self.n_prey > h * w:
            raise ValueError(
                f"n_predators + n_prey must be at most the number of cells ({h * w}), "
                f"got {self.n_predators} + {self.n_prey}"
            )
        if self.move_order not in MOVE_ORDERS:
            raise ValueError(f"move_order must be one of {MOVE_ORDERS}, got {self.move_order!r}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(
                f"observation must be one of {OBSERVATIONS}, got {self.observation!r}"
            )
        for name, (low, high) in _RANGES.items():
            if isinstance(high, float):
                object.__setattr__(self, name, _check_real(name, getattr(self, name), low, high))
        if self.prey_ties is not None:
            if not isinstance(self.prey_ties, str) or self.prey_ties not in PREY_TIES:
                raise ValueError(f"prey_ties must be one of {tuple(PREY_TIES)}, got {self.prey_ties!r}")
            warnings.warn("prey_ties is deprecated: use prey_policy='paper' or 'random_ties'",
                          DeprecationWarning, stacklevel=3)
            policy = PREY_TIES[self.prey_ties]
            if self.prey_policy not in ("paper", policy):
                raise ValueError(f"prey_ties={self.prey_ties!r} contradicts "
                                 f"prey_policy={self.prey_policy!r}; give prey_policy alone")
            object.__setattr__(self, "prey_policy", policy)
            object.__setattr__(self, "prey_ties", None)
        if not isinstance(self.prey_policy, str) or self.prey_policy not in PREY_POLICIES:
            raise ValueError(f"prey_policy must be one of {PREY_POLICIES}, got {self.prey_policy!r}")
        if not isinstance(self.end_on_capture, bool):
            raise ValueError(f"end_on_capture must be True or False, got {self.end_on_capture!r}")
        object.__setattr__(self, "_shape", (h, w))

    @property
    def shape(self) -> tuple[int, int]:
        """The grid as ``(H, W)``."""
        return self._shape

    @property
    def n_sensor_bits(self) -> int:
        """Sensor bits per predator before duplication: ``8 * sensor_range``."""
        return 8 * self.sensor_range

    @property
    def obs_dim(self) -> int:
        """Length of one predator's observation vector."""
        return _OBSERVATION_MODES[self.observation].dim(self.n_sensor_bits)

    @property
    def observation_mode(self) -> Observation:
        """The registered :class:`~pursuit_env.observations.Observation` of ``observation``."""
        return _OBSERVATION_MODES[self.observation]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, accepted back by :meth:`from_dict`."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.init and f.name != "prey_ties"}
        if isinstance(d["grid_size"], tuple):
            d["grid_size"] = list(d["grid_size"])
        return d

    def replace(self, overrides: dict[str, Any] | None = None) -> PursuitConfig:
        """This config with ``overrides`` (option name -> value) applied: the one merge
        of game options. Unknown names are refused by name; the deprecated ``prey_ties``
        overrides this config's prey policy as ``prey_policy`` would."""
        base = self.to_dict()
        overrides = dict(overrides or {})
        if "prey_ties" in overrides and "prey_policy" not in overrides:
            base.pop("prey_policy")
        return type(self).from_dict({**base, **overrides})

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PursuitConfig:
        """Build a config from a dict, rejecting unknown keys by name.

        A saved ``prey_ties`` (files written before ``prey_policy`` existed) is
        read as the prey policy it means.
        """
        d = dict(d)
        known = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown option(s) {unknown}; allowed: {sorted(known - {'prey_ties'})}")
        ties = d.pop("prey_ties", None)
        if ties is not None:
            if not isinstance(ties, str) or ties not in PREY_TIES:
                raise ValueError(f"prey_ties must be one of {tuple(PREY_TIES)}, got {ties!r}")
            d.setdefault("prey_policy", PREY_TIES[ties])
        return cls(**d)


# The ranges the options declare, read once (the checks run at every config built).
_RANGES = options.bounds(PursuitConfig)
