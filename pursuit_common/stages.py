"""Curricula: one concept for every learner, a run played as a sequence of stages.

A curriculum is a list of stages; :class:`Stage` declares the one schema of a
stage, each key an :func:`~pursuit_common.options.option` with its range and what
it sets. A learner uses the keys that make sense for it (its curriculum module's
``STAGE_KEYS``) and refuses the others by name (:func:`check_stage`):

============================  ==========================================  =======
key                           what it sets for the stage                  used by
============================  ==========================================  =======
``game``                      the ``PursuitConfig`` options it changes    GA, RL
                              (absent or ``{}``: the run's own game)
``generations``               its length in generations (the run's        GA
                              remaining generations play the run's game)
``fraction``                  its share of the training budget            RL
``capture_bonus``             bonus per encircled step (GA: fitness;      GA,
                              MARL: reward split over the predators)      MARL
``episodes_per_generation``   episodes per evaluated genome               GA
``reward``                    the vector env's reward mode (own / team)   RL
============================  ==========================================  =======

The GA's curricula are ``evolution.curriculum`` (its stages stay plain dicts in
``config.json``), the RL trainers' are ``baselines.curriculum`` (:class:`Stage`
objects); both check their stages here. The game options of a stage are checked
by the game (``pursuit_env.curriculum``). A stage's ``env`` (the key of GA files
written before the schema was shared) is read as ``game``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pursuit_common.options import option

#: The vector env's reward modes (``reward``).
REWARD_MODES = ("own", "team")
#: Largest bonus per encircled step (the rewards are float32, summed over steps).
MAX_CAPTURE_BONUS = 1e6
#: Largest length of a stage in generations, and episodes per evaluated genome.
MAX_STAGE_GENERATIONS, MAX_STAGE_EPISODES = 100_000_000, 10_000_000
#: Older spellings of a key, read as the key.
ALIASES = {"env": "game"}


@dataclass(frozen=True)
class Stage:
    """One stage of a curriculum (see the module docstring); ``None``: the key is not set.

    Attributes:
        fraction: share of the training budget (> 0; the shares are normalised; RL).
        game: PursuitConfig fields this stage changes (``{}``: the game itself).
        reward: ``"own"`` or ``"team"`` for this stage; ``None`` keeps the run's (RL).
        capture_bonus: bonus per step a prey is encircled (GA: fitness; the MARL
            trainers: reward split over the predators; ``None``: the run's own / none).
        generations: the stage's length in generations (GA).
        episodes_per_generation: episodes per evaluated genome (GA; ``None``: the run's).
    """

    fraction: float | None = option(None, nullable=True,
                                    help="the stage's share of the training budget (RL)")
    game: dict[str, Any] = option(default_factory=dict,
                                  help="the PursuitConfig options the stage changes")
    reward: str | None = option(None, choices=REWARD_MODES, nullable=True,
                                help="the vector env's reward mode, own or team (RL)")
    capture_bonus: float | None = option(
        None, real=(0.0, MAX_CAPTURE_BONUS), nullable=True,
        help="bonus per encircled step (GA: fitness; MARL trainers: reward)")
    generations: int | None = option(None, bound=(0, MAX_STAGE_GENERATIONS), nullable=True,
                                     help="the stage's length in generations (GA)")
    episodes_per_generation: int | None = option(
        None, bound=(1, MAX_STAGE_EPISODES), nullable=True,
        help="episodes per evaluated genome (GA)")

    def __post_init__(self) -> None:
        check_values({f.name: getattr(self, f.name) for f in dataclasses.fields(self)}, "stage ")

    def config(self, base: Any) -> Any:
        """``base`` (a ``PursuitConfig``) with this stage's game options applied."""
        return base.replace(self.game) if self.game else base

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: ``game`` and every key that is set."""
        return {f.name: (dict(v) if f.name == "game" else v) for f in dataclasses.fields(self)
                if (v := getattr(self, f.name)) is not None}


#: The one schema of a curriculum stage: key -> what it sets (the options' help).
STAGE_KEYS: dict[str, str] = {f.name: f.metadata["option"].help for f in dataclasses.fields(Stage)}


def check_values(stage: dict[str, Any], where: str) -> None:
    """The ranges :class:`Stage` declares, over the keys ``stage`` sets; a ``ValueError``
    names ``where`` and the key (``stages[0].generations must be ...``)."""
    declared = {f.name: f.metadata["option"] for f in dataclasses.fields(Stage)}
    for key, v in stage.items():
        opt = declared[key]
        if v is None and opt.nullable:
            continue
        if key == "fraction":
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"{where}fraction must be a number > 0, got {v!r}")
        elif key == "game":
            if not isinstance(v, dict):
                raise ValueError(f"{where}game must be an object of game options, got {v!r}")
        elif opt.bound is not None:
            low, high = opt.bound
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ValueError(f"{where}{key} must be an integer in {low}..{high}, got {v!r}")
        elif opt.real is not None:
            low, high = opt.real
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or not low <= v <= high:
                raise ValueError(f"{where}{key} must be a number in [{low:g}, {high:g}] or null, "
                                 f"got {v!r}")
        elif (choices := opt.allowed()) is not None and v not in choices:
            raise ValueError(f"{where}{key} must be one of {choices} or null, got {v!r}")


def check_stage(i: int, stage: Any, keys: tuple[str, ...], required: tuple[str, ...] = ()
                ) -> dict[str, Any]:
    """Stage ``i`` as a plain dict of the learner's ``keys`` (a subset of
    :data:`STAGE_KEYS`), its values in the declared ranges; a ``ValueError`` names the
    stage and the key at the first problem (an unknown or missing key, a value out of
    range, a ``game`` that is not a dict)."""
    if not isinstance(stage, dict):
        raise ValueError(f"stages[{i}] must be a dict with keys {keys}, got {stage!r}")
    out = {}
    for k, v in stage.items():
        name = ALIASES.get(k, k)
        if name in out:
            raise ValueError(f"stages[{i}] gives {name!r} twice (as {k!r} and {name!r})")
        out[name] = v
    unknown = sorted(set(out) - set(keys))
    if unknown:
        raise ValueError(f"stages[{i}] has unknown stage key(s) {unknown}; allowed: {list(keys)}")
    missing = [k for k in required if k not in out]
    if missing:
        raise ValueError(f"stages[{i}] must be an object with {', '.join(map(repr, missing))}, "
                         f"got {stage!r}")
    if out.get("game", {}) is None:
        out["game"] = {}
    check_values(out, f"stages[{i}].")
    if "game" in out:
        out["game"] = dict(out["game"])
    return out


__all__ = ["ALIASES", "MAX_CAPTURE_BONUS", "REWARD_MODES", "STAGE_KEYS", "Stage", "check_stage",
           "check_values"]
