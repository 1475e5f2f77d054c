"""Curricula: one concept for every learner, a run played as a sequence of stages.

A curriculum is a list of *stages*, each a plain dict with keys from one schema,
:data:`STAGE_KEYS`; a learner uses the keys that make sense for it and refuses
the others by name:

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

The GA's curricula are ``evolution.curriculum``, the RL trainers' are
``baselines.curriculum``; both read their stages with :func:`check_stage`. A
GA stage's ``env`` (the key of files written before the schema was shared) is
read as ``game``.
"""

from __future__ import annotations

from typing import Any

from pursuit_env.config import PursuitConfig

#: The one schema of a curriculum stage: key -> what it sets.
STAGE_KEYS: dict[str, str] = {
    "game": "the PursuitConfig options the stage changes",
    "generations": "the stage's length in generations (GA)",
    "fraction": "the stage's share of the training budget (RL)",
    "capture_bonus": "bonus per encircled step (GA: fitness; MARL trainers: reward)",
    "episodes_per_generation": "episodes per evaluated genome (GA)",
    "reward": "the vector env's reward mode, own or team (RL)",
}
#: Older spellings of a key, read as the key.
ALIASES = {"env": "game"}


def check_stage(i: int, stage: Any, keys: tuple[str, ...], required: tuple[str, ...] = ()
                ) -> dict[str, Any]:
    """Stage ``i`` as a plain dict of the learner's ``keys`` (a subset of
    :data:`STAGE_KEYS`), ``game`` a dict of option names; a ``ValueError`` names the
    stage and the key at the first problem (an unknown or missing key, a ``game``
    that is not a dict or names no option)."""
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
    game = out.get("game", {})
    if game is None:
        game = {}
    if not isinstance(game, dict):
        raise ValueError(f"stages[{i}].game must be a dict of PursuitConfig fields, got {game!r}")
    known = set(PursuitConfig().to_dict()) | {"prey_ties"}
    bad = sorted(set(game) - known)
    if bad:
        raise ValueError(f"stages[{i}].game: unknown option(s) {bad}; allowed: {sorted(known)}")
    if "game" in out:
        out["game"] = dict(game)
    return out


def stage_game(i: int, base: dict[str, Any], stage: dict[str, Any]) -> dict[str, Any]:
    """The full game options of stage ``i``: ``base`` with the stage's ``game`` on top,
    validated (a bad value names the stage)."""
    game = {**base, **stage.get("game", {})}
    try:
        PursuitConfig.from_dict(dict(game))
    except ValueError as exc:
        raise ValueError(f"stages[{i}].game: {exc}") from None
    return game
