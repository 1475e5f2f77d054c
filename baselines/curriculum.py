"""Training curricula for the SB3 baselines: a list of stages, each a game and a share of the budget.

A stage is data in the one stage schema of every learner (``pursuit_env.curriculum``;
the GA's ``evolution.curriculum`` reads the same keys): the share of the training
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
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pursuit_env.config import PursuitConfig
from pursuit_env.curriculum import check_stage

REWARD_MODES = ("own", "team")
#: The keys of the shared stage schema an RL stage uses (``capture_bonus``: the MARL
#: trainers only; the SB3 trainers refuse it).
STAGE_KEYS = ("fraction", "game", "reward", "capture_bonus")


@dataclass(frozen=True)
class Stage:
    """One stage of a curriculum.

    Attributes:
        fraction: share of the training budget (> 0; the shares are normalised).
        game: PursuitConfig fields this stage changes (``{}``: the game itself).
        reward: ``"own"`` or ``"team"`` for this stage; ``None`` keeps the run's.
        capture_bonus: reward per step a prey is encircled, split over the predators
            (the MARL trainers; ``None``: none).
    """

    fraction: float
    game: dict[str, Any] = field(default_factory=dict)
    reward: str | None = None
    capture_bonus: float | None = None

    def __post_init__(self) -> None:
        f = self.fraction
        if isinstance(f, bool) or not isinstance(f, int | float) or not math.isfinite(f) or f <= 0:
            raise ValueError(f"stage fraction must be a number > 0, got {f!r}")
        if not isinstance(self.game, dict):
            raise ValueError(f"stage game must be an object of game options, got {self.game!r}")
        if self.reward is not None and self.reward not in REWARD_MODES:
            raise ValueError(f"stage reward must be one of {REWARD_MODES} or null, got {self.reward!r}")
        b = self.capture_bonus
        if b is not None and (isinstance(b, bool) or not isinstance(b, int | float)
                              or not math.isfinite(b) or not 0 <= b <= 1e6):
            raise ValueError(f"stage capture_bonus must be a number in [0, 1e6] or null, got {b!r}")
        PursuitConfig().replace(self.game)  # names and values

    def config(self, base: PursuitConfig) -> PursuitConfig:
        """``base`` with this stage's game options applied."""
        return base.replace(self.game) if self.game else base

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, accepted back by :func:`parse_curriculum`."""
        d: dict[str, Any] = {"fraction": self.fraction, "game": dict(self.game)}
        if self.reward is not None:
            d["reward"] = self.reward
        if self.capture_bonus is not None:
            d["capture_bonus"] = self.capture_bonus
        return d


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
        stages.append(Stage(item["fraction"], dict(item.get("game") or {}), item.get("reward"),
                            item.get("capture_bonus")))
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


__all__ = ["CURRICULA", "Stage", "parse_curriculum", "stage_steps"]
