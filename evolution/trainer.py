"""The trainer: R independent GA runs evolving in lockstep (EvoJAX's "trainer").

One :class:`EvolveConfig` holds every argument (CleanRL style). A run's result
depends only on its own seed: its initial population, its GA generator and the
episode seeds of each generation are all derived from ``(run_seed, generation)``,
so a run gives the same numbers alone, among 450 in lockstep, on a Ray worker,
or resumed from a checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evolution import bounds as B
from evolution import curriculum, options, selection
from evolution.evaluate import EVALUATIONS, Evaluator
from evolution.network import NetworkSpec, random_genomes
from evolution.options import option
from evolution.selection import GAState, Operators
from pursuit_common.atomic import atomic_savez
from pursuit_env import rng as R
from pursuit_env.config import PursuitConfig

METRIC_COLUMNS = ("team_reward", "captured_steps", "capture_events", "best_fitness",
                  "mean_fitness", "capture_rate")
CHECKPOINT_VERSION = 1
# Offsets that keep the derived seed streams of a run apart.
_GA_STREAM, _FINAL_STREAM = 1 << 40, 1 << 41
# Checkpoint keys of the selection method's own state (``GAState.extra``).
EXTRA_PREFIX = "method_"


@dataclass(frozen=True)
class EvolveConfig:
    """Everything needed to (re)run an evolution.

    Each field is an :func:`evolution.options.option` that declares its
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
        0.0, recipe=3.0,
        help="fitness bonus per step with the prey encircled (default {recipe}, "
             "{default} with --paper: the paper's f1 + f2)")
    checkpoint_every: int = option(500, bound=(0, B.MAX_GENERATIONS), resume="free")
    final_episodes: int = option(
        50, bound=(1, B.MAX_EPISODES), recipe=500,
        help="held-out episodes per genome to pick the best team")
    # ``pursuit evolve --curriculum NAME`` (``evolution.commands``) names the stages.
    stages: tuple = option((), flag=False, recipe="encircle")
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
        cb = self.capture_bonus
        if isinstance(cb, bool) or not isinstance(cb, int | float) or not 0 <= cb < 1e6:
            raise ValueError(f"capture_bonus must be a number >= 0, got {cb!r}")
        env = self.env_config()  # validate the game options now
        self.resolved_stages()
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
        """The game as a validated :class:`PursuitConfig`."""
        return PursuitConfig.from_dict(dict(self.env))

    def resolved_stages(self) -> list[curriculum.Stage]:
        """The curriculum's stages, then the final phase, every setting filled in."""
        return curriculum.resolve(self.stages, dict(self.env), self.capture_bonus,
                                  self.episodes_per_generation)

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


def derived_seeds(run_seeds: np.ndarray, stream: int) -> np.ndarray:
    """A 63-bit seed from ``(run_seed, stream)`` for every run, (R,) int64; pure,
    used for every derived stream."""
    seeds = np.ascontiguousarray(run_seeds, np.int64)
    return (R.seed_runs(seeds, 1, int(stream))[:, 0] >> np.uint64(1)).astype(np.int64)


def derived_seed(run_seed: int, stream: int) -> int:
    """:func:`derived_seeds` of one run."""
    return int(derived_seeds(np.array([int(run_seed)]), stream)[0])


class Evolution:
    """R runs of one configuration, evolving in lockstep.

    Args:
        config: the configuration.
        run_seeds: one seed per run (default: ``[config.seed]``).
    """

    def __init__(self, config: EvolveConfig, run_seeds: list[int] | None = None) -> None:
        self.config = config
        self.run_seeds = [int(s) for s in (run_seeds if run_seeds is not None else [config.seed])]
        if not self.run_seeds or any(s < 0 for s in self.run_seeds):
            raise ValueError("run seeds must be a non-empty list of non-negative integers")
        self._seed_array = np.array(self.run_seeds, np.int64)
        self.env = config.env_config()
        self.selection = selection.make(config.method, config.population, config.operators,
                                        config.network, config.fitness_memory)
        self.stages = config.resolved_stages()
        self.evaluators = [
            Evaluator(PursuitConfig.from_dict(dict(s.game)), config.network, config.evaluation,
                      s.episodes_per_generation, config.same_episodes, s.capture_bonus)
            for s in self.stages]
        self.evaluator = self.evaluators[-1]
        n_runs, p = len(self.run_seeds), config.population
        pop = np.empty((n_runs, p, config.network.genome_bits), np.uint8)
        for r, s in enumerate(self.run_seeds):
            pop[r] = random_genomes(config.network, (p,), np.random.default_rng(s))
        rng = np.array([R.seed_worlds(s, 1, _GA_STREAM)[0] for s in self.run_seeds], np.uint64)
        self.state = GAState(pop, np.full((n_runs, p), np.nan), rng, 0)
        self.metrics = np.zeros((n_runs, config.generations, len(METRIC_COLUMNS)), np.float32)
        # Cost of each generation: (episodes played, env steps played) per run.
        self.cost = np.zeros((config.generations, 2), np.int64)

    @property
    def generation(self) -> int:
        """Generations completed."""
        return self.state.generation

    def step(self) -> np.ndarray:
        """One generation for every run; returns its metrics row (R, 6)."""
        g = self.state.generation
        stage = curriculum.stage_at(self.stages, g)
        if g > 0 and stage.index != curriculum.stage_at(self.stages, g - 1).index:
            # A pure function of g, so a resumed run makes the same call.
            self.selection.fitness_changed(self.state)
        asked = self.selection.ask(self.state)
        seeds = derived_seeds(self._seed_array, g)
        evaluator = self.evaluators[stage.index]
        ev = evaluator(self.state.population, asked, seeds)
        self.selection.tell(self.state, asked, self.selection.score(self.state, asked, ev))
        row = np.stack([ev.team_reward, ev.captured_steps, ev.capture_events,
                        ev.fitness.max(axis=1), ev.fitness.mean(axis=1), ev.captured], axis=1)
        if g < self.metrics.shape[1]:
            self.metrics[:, g] = row
            episodes = stage.episodes_per_generation * (
                asked.shape[1] if self.config.evaluation == "class" else 1)
            self.cost[g] = episodes, episodes * evaluator.env.max_cycles
        return row

    def final_fitness(self, episodes: int | None = None) -> np.ndarray:
        """Every genome's fitness on held-out episodes, (R, P); no GA state changes."""
        episodes = episodes or self.config.final_episodes
        ev = Evaluator(self.env, self.config.network, self.config.evaluation, episodes, True,
                       self.config.capture_bonus)
        n_runs, p = self.state.fitness.shape
        asked = np.broadcast_to(np.arange(p), (n_runs, p)).copy()
        seeds = derived_seeds(self._seed_array, _FINAL_STREAM)
        return ev(self.state.population, asked, seeds).fitness

    def best_teams(self, fitness: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Every run's best team and its score: (R, T, L) genomes, (R,).

        Under class evaluation the team is the genome of highest ``fitness``
        (default: :meth:`final_fitness`; ties to the lowest slot), T = 1; under
        team evaluation it is the whole population, scored by its summed fitness.
        """
        fitness = self.final_fitness() if fitness is None else fitness
        pop = self.state.population
        if self.config.evaluation == "team":
            return pop.copy(), fitness.sum(axis=1)
        best = np.argmax(fitness, axis=1)
        rows = np.arange(pop.shape[0])
        return pop[rows, best][:, None].copy(), fitness[rows, best]

    def best_team(self, r: int = 0, fitness: np.ndarray | None = None) -> np.ndarray:
        """Genomes of run ``r``'s best team: (1, L) under class, (P, L) under team."""
        if self.config.evaluation == "team":
            return self.state.population[r].copy()
        return self.best_teams(fitness)[0][r]

    # -- checkpoints -----------------------------------------------------------
    def save_checkpoint(self, path: str | Path) -> None:
        """Write the full state atomically (temp file in the same folder, then rename)."""
        g = self.state.generation
        atomic_savez(path, version=np.int64(CHECKPOINT_VERSION),
                     config=np.array(json.dumps(self.config.to_dict())),
                     run_seeds=np.array(self.run_seeds, np.int64),
                     population=self.state.population, fitness=self.state.fitness,
                     rng=self.state.rng, generation=np.int64(g), metrics=self.metrics[:, :g],
                     cost=self.cost[:g],
                     **{EXTRA_PREFIX + k: v for k, v in self.state.extra.items()})

    def load_checkpoint(self, path: str | Path) -> None:
        """Restore a checkpoint written by :meth:`save_checkpoint` for this config.

        Every entry is validated first (``evolution.files``): a checkpoint of
        another run, or one with a missing, misshapen, mistyped or non-finite
        entry (the method's own state included) is refused with one line
        naming the entry, and nothing is restored.
        """
        from evolution import files

        where = f"checkpoint {path}"
        data = files.read_npz(Path(path))
        if "version" not in data:
            raise ValueError(f"{where} is missing 'version'")
        if data["version"].shape != () or data["version"].dtype.kind not in "iu" \
                or int(data["version"]) != CHECKPOINT_VERSION:
            raise ValueError(f"{where} has an unknown version")
        saved = files.checkpoint_config(data, where)
        mine = self.config.to_dict()
        theirs = saved.to_dict()
        diff = sorted(k for k in mine if k not in ("generations", "checkpoint_every",
                                                   "final_episodes") and mine[k] != theirs[k])
        if diff:
            raise ValueError(f"{where} does not match this run (differs in: {diff})")
        if "run_seeds" in data and (data["run_seeds"].shape != self._seed_array.shape
                                    or list(data["run_seeds"]) != self.run_seeds):
            raise ValueError(f"{where} does not match this run (differs in: ['run_seeds'])")
        g = files.check_checkpoint(data, self, where, EXTRA_PREFIX)
        extra = {k[len(EXTRA_PREFIX):]: v.copy() for k, v in data.items()
                 if k.startswith(EXTRA_PREFIX)}
        self.state = GAState(data["population"].copy(), data["fitness"].copy(),
                             data["rng"].copy(), g, extra)
        self.metrics[:, :g] = data["metrics"]
        self.cost[:g] = data["cost"]
