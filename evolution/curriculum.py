"""Incremental evolution: a curriculum of games and fitness settings, as data.

A curriculum is a list of *stages* played before the run's own game, in the one
stage schema of every learner (:class:`pursuit_common.stages.Stage`). Each stage is a plain
dict, so changing a stage is a one-line data change::

    {"generations": 1500, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20,
     "episodes_per_generation": 10}

``game`` holds :class:`~pursuit_env.config.PursuitConfig` overrides laid over the
run's ``env`` (``env`` is read as ``game``); ``capture_bonus`` and ``episodes_per_generation`` replace the
run's values for the stage (absent: the run's own). Stages run in order from
generation 0; once their generations are used up, the remaining generations of
the run play the run's own game and fitness (the *final phase*), and the final
pick of the best team is always made there. The stage of a generation depends
only on the generation number, so a resumed run replays the same schedule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pursuit_common.stages import check_stage
from pursuit_env.config import PursuitConfig
from pursuit_env.curriculum import check_game, stage_game

#: The keys of the shared stage schema a GA stage uses.
STAGE_KEYS = ("generations", "game", "capture_bonus", "episodes_per_generation")

# Named curricula for ``pursuit evolve --curriculum``. "encircle" is the default
# of ``pursuit evolve``: a prey that breaks its ties at random is caught by the
# stepping stones (approach, then EAT) that the paper's prey punishes, and a
# bonus per encircled step pays for them (10 episodes per evaluation); then the
# paper's prey and fitness with the run's own 20 episodes per evaluation.
CURRICULA: dict[str, tuple[dict[str, Any], ...]] = {
    "none": (),
    "encircle": (
        {"generations": 2000, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20.0,
         "episodes_per_generation": 10},
    ),
}


@dataclass(frozen=True)
class Phase:
    """One phase of a run, a stage with every setting filled in: the game, the fitness
    and the evaluation effort.

    Attributes:
        generations: generations in this stage (the final phase: the rest).
        game: the full game options of the stage.
        capture_bonus: fitness bonus per encircled step.
        episodes_per_generation: episodes per evaluated genome.
        index: position in the curriculum (``len(stages)`` for the final phase).
        config: ``game`` as the validated :class:`PursuitConfig` (built once, here).
    """

    generations: int
    game: dict[str, Any]
    capture_bonus: float
    episodes_per_generation: int
    index: int
    config: PursuitConfig


def check_stages(stages: Any) -> tuple[dict[str, Any], ...]:
    """Validate a curriculum and return it as a tuple of plain dicts.

    Raises ``ValueError`` naming the stage and field at the first bad entry.
    """
    if isinstance(stages, str):
        if stages not in CURRICULA:
            raise ValueError(f"curriculum must be one of {tuple(CURRICULA)}, got {stages!r}")
        stages = CURRICULA[stages]
    if not isinstance(stages, list | tuple):
        raise ValueError(f"stages must be a list of stage dicts, got {type(stages).__name__}")
    out = []
    for i, s in enumerate(stages):
        s = check_stage(i, s, STAGE_KEYS)  # the keys' ranges: pursuit_common.stages.Stage
        if s.get("generations") is None:
            raise ValueError(f"stages[{i}].generations must be an integer >= 0, "
                             f"got {s.get('generations')!r}")
        check_game(i, s.get("game") or {})
        out.append(s)
    return tuple(out)


def resolve(stages: tuple[dict[str, Any], ...], env: dict[str, Any], capture_bonus: float,
            episodes: int, game: PursuitConfig | None = None) -> list[Phase]:
    """The stages with every setting filled in, then the final phase (generations 0: the
    rest) on the run's own ``env`` options, whose game is ``game`` (built from ``env`` if
    None).

    Each stage's game is validated here (a bad override names its field).
    """
    out = []
    for i, s in enumerate(stages):
        options, config = stage_game(i, env, s)
        own = {k: v for k, v in s.items() if v is not None}  # null: the run's own value
        out.append(Phase(int(s["generations"]), options,
                         float(own.get("capture_bonus", capture_bonus)),
                         int(own.get("episodes_per_generation", episodes)), i, config))
    game = game if game is not None else PursuitConfig.from_dict(dict(env))
    out.append(Phase(0, dict(env), float(capture_bonus), int(episodes), len(stages), game))
    return out


def stage_at(stages: list[Phase], generation: int) -> Phase:
    """The stage that plays ``generation`` (0-based); past the curriculum, the final phase."""
    start = 0
    for s in stages[:-1]:
        if generation < start + s.generations:
            return s
        start += s.generations
    return stages[-1]


def own_game_warning(stages: tuple[dict[str, Any], ...], generations: int) -> str | None:
    """One line saying that ``generations`` ends inside the curriculum, or None.

    The run's own game (the final phase) then plays no generation; the final
    pick of the best team still plays it.
    """
    total = sum(int(s["generations"]) for s in stages)
    if not stages or generations > total:
        return None
    return (f"--generations {generations} ends inside the curriculum (its stages take "
            f"{total} generations), so the run's own game gets no generations; give "
            f"--generations above {total} or --curriculum none")


def stage_marks(stages: list[Phase], generations: int) -> list[tuple[int, str]]:
    """``(generation, label)`` where each stage after the first begins, within ``generations``.

    The generation is the last one of the stage before (1-based, as in
    ``metrics.csv``), so a vertical line there separates the two stages.
    """
    marks, start = [], 0
    for prev, nxt in zip(stages[:-1], stages[1:], strict=False):
        start += prev.generations
        if start >= generations:
            break
        what = (f"prey {nxt.config.prey_policy}, "
                f"bonus {nxt.capture_bonus:g}, {nxt.episodes_per_generation} ep.")
        name = "the run's own game" if nxt.index == len(stages) - 1 else f"stage {nxt.index + 1}"
        marks.append((start, f"{name} ({what})"))
    return marks
