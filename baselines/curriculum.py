"""Training curricula for the SB3 baselines: a list of stages, each a game and a share of the budget.

A stage is a :class:`~pursuit_common.stages.Stage`, the one stage schema of every
learner (the GA's ``evolution.curriculum`` reads the same keys): the share of the training
budget it gets (``fraction``), the game options it changes (``game``, fields of
:class:`~pursuit_env.config.PursuitConfig`) and, optionally, the reward mode of
the vector env (``reward``: ``"own"`` or ``"team"``). The last stage is
usually the game itself (no changes), so the model ends on the game it is
evaluated on. :func:`parse_curriculum` reads a named curriculum
(:data:`CURRICULA`) or a JSON list of stages, e.g.::

    [{"fraction": 0.4, "game": {"prey_policy": "random_ties"}}, {"fraction": 0.6}]

:func:`stage_steps` splits a budget of agent-steps over the stages.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pursuit_common.stages import REWARD_MODES, Stage, check_stage
from pursuit_env.config import PursuitConfig
from pursuit_env.curriculum import check_game

#: The keys of the shared stage schema an RL stage uses (``capture_bonus``: the MARL
#: trainers only; the SB3 trainers refuse it).
STAGE_KEYS = ("fraction", "game", "reward", "capture_bonus")


#: Named curricula. ``random-ties``: the prey breaks ties between equally good
#: moves at random for the first 40% of training, then plays the paper's rule.
CURRICULA: dict[str, tuple[Stage, ...]] = {
    "none": (Stage(1.0),),
    "random-ties": (Stage(0.4, {"prey_policy": "random_ties"}), Stage(0.6)),
    # The GA's curriculum (evolution's "encircle"), for the MARL trainers: a prey that
    # breaks its ties at random and a bonus per encircled step, then the paper's game.
    "encircle": (Stage(0.4, {"prey_policy": "random_ties"}, capture_bonus=20.0), Stage(0.6)),
}


def parse_curriculum(spec: str | Sequence[Any] | None) -> tuple[Stage, ...]:
    """Stages from a name in :data:`CURRICULA`, a JSON list (text or a file), or a list.

    A list's items are :class:`Stage` objects or dicts with ``fraction``,
    optional ``game``, ``reward`` and ``capture_bonus``. ``None`` means ``"none"``
    (one stage: the game itself).
    """
    if spec is None:
        return CURRICULA["none"]
    if isinstance(spec, str):
        if spec in CURRICULA:
            return CURRICULA[spec]
        text = spec
        if not spec.lstrip().startswith("[") and Path(spec).is_file():
            text = Path(spec).read_text()
        from pursuit_common.schema import MAX_JSON_DEPTH, json_depth

        if json_depth(text) > MAX_JSON_DEPTH:
            raise ValueError(f"curriculum nests deeper than {MAX_JSON_DEPTH} levels")
        try:
            spec = json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            raise ValueError(f"curriculum must be one of {sorted(CURRICULA)}, a JSON list of stages "
                             f"or a file holding one, got {spec!r:.80}") from None
    if not isinstance(spec, list | tuple) or not spec:
        raise ValueError(f"curriculum must be a non-empty list of stages, got {spec!r}")
    stages = []
    for i, item in enumerate(spec):
        if isinstance(item, Stage):
            stages.append(item)
            continue
        item = check_stage(i, item, STAGE_KEYS, required=("fraction",))
        check_game(i, item.get("game") or {})
        stage = Stage(item["fraction"], dict(item.get("game") or {}), item.get("reward"),
                      item.get("capture_bonus"))
        stage.config(PursuitConfig())  # the game options' values
        stages.append(stage)
    return tuple(stages)


def stage_steps(timesteps: int, stages: Sequence[Stage]) -> list[int]:
    """Agent-steps per stage: ``timesteps`` split by the stages' fractions (sums to ``timesteps``).

    Every stage gets at least one step when ``timesteps >= len(stages)``.
    """
    total = sum(s.fraction for s in stages)
    cuts = [round(timesteps * sum(s.fraction for s in stages[:k + 1]) / total) for k in range(len(stages))]
    steps = [b - a for a, b in zip([0, *cuts[:-1]], cuts, strict=True)]
    if timesteps >= len(stages):
        for k in range(len(steps)):
            if steps[k] < 1:  # borrow from the largest stage
                j = max(range(len(steps)), key=steps.__getitem__)
                steps[j] -= 1
                steps[k] += 1
    return steps


__all__ = ["CURRICULA", "REWARD_MODES", "Stage", "parse_curriculum", "stage_steps"]
