"""The game's part of a curriculum stage: the ``game`` options it changes.

The one stage schema of every learner (its keys, their ranges, the learners' use
of them) is :mod:`pursuit_common.stages`; a stage's ``game`` names
:class:`~pursuit_env.config.PursuitConfig` options, which the game checks here:
their names (:func:`check_game`) and, laid over a base game, their values
(:func:`stage_game`).
"""

from __future__ import annotations

from typing import Any

from pursuit_env.config import PursuitConfig


def check_game(i: int, game: dict[str, Any]) -> None:
    """The option names of stage ``i``'s ``game``; a ``ValueError`` names the stage and
    the unknown options."""
    known = set(PursuitConfig().to_dict()) | {"prey_ties"}
    bad = sorted(set(game) - known)
    if bad:
        raise ValueError(f"stages[{i}].game: unknown option(s) {bad}; allowed: {sorted(known)}")


def stage_game(i: int, base: dict[str, Any], stage: dict[str, Any]
               ) -> tuple[dict[str, Any], PursuitConfig]:
    """The full game options of stage ``i``, ``base`` with the stage's ``game`` on top, and
    the game they make (a bad value names the stage)."""
    game = {**base, **(stage.get("game") or {})}
    try:
        return game, PursuitConfig.from_dict(dict(game))
    except ValueError as exc:
        raise ValueError(f"stages[{i}].game: {exc}") from None
