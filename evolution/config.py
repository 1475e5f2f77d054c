"""``EvolveConfig``: every argument of an evolution, one declaration a field.

Each field is a :func:`pursuit_common.options.option` that declares its
``pursuit evolve`` flag, its bound or choices, its rule under ``--resume`` and its
presets (docs/architecture.md). The trainer (:mod:`evolution.trainer`) runs it; the
run folder's readers (:mod:`evolution.files`) read it back.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from evolution import bounds as B
from evolution import curriculum, selection
from evolution.evaluate import EVALUATIONS
from evolution.network import NetworkSpec
from evolution.selection import Operators
from pursuit_common import options
from pursuit_common.options import option
from pursuit_common.stages import MAX_CAPTURE_BONUS
from pursuit_env.config import PursuitConfig


@dataclass(frozen=True)
class EvolveConfig:
    """Everything needed to (re)run an evolution.

    Each field is an :func:`pursuit_common.options.option` that declares its
    ``pursuit evolve`` flag, its bound or choices (checked here, when the config
    is built, and by the flag), its rule under ``--resume`` and its value under the
    ``recipe`` (plain ``pursuit evolve``) and ``paper`` (``--paper``) presets; the
    defaults are the paper's single-stage setting. Adding a field here adds all of
    them (docs/architecture.md).

    Attributes:
        method: selection method (``evolution.selection.methods()``).
        generations: generations; one tournament counts as one generation.
        population: genomes per run (the paper: 20 "classes of robots").
        evaluation: ``"class"`` or ``"team"`` (see ``evolution.evaluate``).
        episodes_per_generation: episodes per fitness evaluation.
        fitness_memory: what a genome is selected on: ``"last"``, its latest
            evaluation (the paper), or ``"lifetime"``, the mean of every evaluation
            since it was born or the fitness last changed (the tournaments).
        same_episodes: a generation's genomes meet the same episode seeds.
        seed: base seed; run ``i`` of a lockstep batch uses ``seed + i`` unless
            seeds are given explicitly.
        operators: crossover / mutation settings.
        network: genome-to-network rules.
        env: the game's options (``PursuitConfig`` fields).
        capture_bonus: fitness bonus per step with the prey encircled (0 = the
            paper's fitness); metrics' team reward never includes it.
        checkpoint_every: generations between checkpoints (0: only at the end).
        final_episodes: held-out episodes per genome to pick the best team at the end.
        stages: a curriculum played before the run's own game, a tuple of stage
            dicts (``evolution.curriculum``); empty: the run's game throughout.
        restarts: independent runs of this configuration that :func:`evolution.run.evolve`
            evolves in lockstep; the best team over all of them (by held-out
            ``final_fitness``) is the result (``evolution.restarts``). Restart 0
            uses ``seed`` itself, so ``restarts=1`` is the single run. Lockstep
            sweeps that pass their own run seeds to :class:`Evolution` ignore it.
    """

    method: str = option("tournament-2d", choices=selection.methods)
    generations: int = option(
        5000, bound=(0, B.MAX_GENERATIONS), resume="free", recipe=9000,
        help="generations in all, curriculum included (one tournament = one generation; "
             "default {recipe}, {default} with --paper)")
    population: int = option(20, bound=(2, B.MAX_POPULATION), help="genomes per run")
    evaluation: str = option("class", choices=EVALUATIONS)
    episodes_per_generation: int = option(
        1, bound=(1, B.MAX_EPISODES), recipe=10,
        help="episodes per evaluated genome in the run's own game, selection on their mean "
             "(default {recipe}, {default} with --paper; a curriculum stage may set its own: "
             "'encircle' plays 10)")
    fitness_memory: str = option(
        "last", choices=selection.FITNESS_MEMORY, recipe="lifetime",
        help="select on a genome's latest evaluation ('last') or on the mean of all its "
             "evaluations since it was born or the fitness last changed ('lifetime', the "
             "tournaments; default {recipe}, {default} with --paper)")
    same_episodes: bool = option(
        True, flag="--different-episodes", negate=True,
        help="each genome meets its own episodes (default: a generation shares them)")
    seed: int = option(0, bound=(0, B.MAX_EVOLVE_SEED))
    operators: Operators = option(default_factory=Operators, nested=True)
    network: NetworkSpec = option(default_factory=NetworkSpec, nested=True)
    # The game's flags are PursuitConfig's own (``pursuit_env.cli_args``).
    env: dict[str, Any] = field(default_factory=dict)
    capture_bonus: float = option(
        0.0, real=(0.0, MAX_CAPTURE_BONUS), recipe=3.0,
        help="fitness bonus per step with the prey encircled (default {recipe}, "
             "{default} with --paper: the paper's f1 + f2)")
    checkpoint_every: int = option(500, bound=(0, B.MAX_GENERATIONS), resume="free")
    final_episodes: int = option(
        50, bound=(1, B.MAX_EPISODES), recipe=500,
        help="held-out episodes per genome to pick the best team")
    # ``pursuit evolve --curriculum NAME`` (``evolution.commands``) names the stages.
    stages: tuple = option((), flag=False, recipe="encircle", spelled="--curriculum")
    restarts: int = option(
        1, bound=(1, B.MAX_RESTARTS), recipe=2,
        help="independent runs evolved in lockstep; the best team over them by held-out "
             "fitness is the result")

    def __post_init__(self) -> None:
        options.check(self)
        object.__setattr__(self, "stages", curriculum.check_stages(self.stages))
        if not isinstance(self.same_episodes, bool):
            raise ValueError(f"same_episodes must be true or false, got {self.same_episodes!r}")
        if not isinstance(self.env, dict):
            raise ValueError(f"env must be a dict of PursuitConfig fields, got {self.env!r}")
        for name, cls in (("operators", Operators), ("network", NetworkSpec)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        # The game and the curriculum's phases are built (so validated) once, here.
        env = PursuitConfig.from_dict(dict(self.env))
        object.__setattr__(self, "_game", env)
        object.__setattr__(self, "_phases", tuple(curriculum.resolve(
            self.stages, dict(self.env), self.capture_bonus, self.episodes_per_generation, env)))
        if self.evaluation == "team" and self.population != env.n_predators:
            raise ValueError(f"team evaluation needs population size == n_predators "
                             f"({env.n_predators}), got population {self.population}")
        selection.make(self.method, self.population, self.operators, self.network,
                       self.fitness_memory)
        if selection.registry[self.method].needs_class_evaluation and self.evaluation != "class":
            raise ValueError(f"method {self.method!r} needs evaluation 'class' (per-genome "
                             f"behaviour), got evaluation {self.evaluation!r}")
        B.check_work(self)

    def episodes_per_generation_played(self) -> int:
        """Episodes one generation of one run plays: every genome the method asks
        for (all P under total competition, the 16 of a tournament) times
        ``episodes_per_generation`` under class evaluation; the shared episodes
        under team evaluation."""
        if self.evaluation == "team":
            return self.episodes_per_generation
        return selection.registry[self.method].evaluated_per_generation(self.population) \
            * self.episodes_per_generation

    def env_config(self) -> PursuitConfig:
        """The game as a validated :class:`PursuitConfig` (built with the config)."""
        return self._game

    def resolved_stages(self) -> list[curriculum.Phase]:
        """The curriculum's stages, then the final phase, every setting filled in (built
        with the config)."""
        return list(self._phases)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (``config.json``)."""
        d = dataclasses.asdict(self)
        d["env"] = self.env_config().to_dict()
        d["stages"] = [dict(s) for s in self.stages]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvolveConfig:
        """Inverse of :meth:`to_dict`; unknown keys are rejected by name."""
        if not isinstance(d, dict):
            raise ValueError(f"an evolve config must be an object of EvolveConfig fields, "
                             f"got {type(d).__name__}")
        d = dict(d)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown evolve option(s) {unknown}; allowed: {sorted(known)}")
        for name, part in (("operators", Operators), ("network", NetworkSpec)):
            if name in d:
                if not isinstance(d[name], dict):
                    raise ValueError(f"{name} must be an object of {part.__name__} fields, "
                                     f"got {d[name]!r}")
                allowed = {f.name for f in dataclasses.fields(part)}
                bad = sorted(set(d[name]) - allowed)
                if bad:
                    raise ValueError(f"{name} has unknown key(s) {bad}; allowed: "
                                     f"{sorted(allowed)}")
                d[name] = part(**d[name])
        return cls(**d)


#: What ``pursuit evolve`` runs with no flags: the fields' ``recipe`` values over their
#: defaults, which stay the paper's single-stage setting (``pursuit experiment``). Two
#: restarts, and 500 held-out episodes per genome for the final pick: with 50 the pick
#: among 20 genomes x 2 restarts often takes a lucky estimate (held-out up to 11 points
#: below its pick score); 500 cost about 1% of the run's episodes.
#: ``EvolveConfig(**DEFAULT_RECIPE)`` is that run (``stages`` names a curriculum).
DEFAULT_RECIPE: dict[str, Any] = options.preset(EvolveConfig, "recipe")
