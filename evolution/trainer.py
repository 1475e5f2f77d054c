"""The trainer: R independent GA runs evolving in lockstep (EvoJAX's "trainer").

One :class:`EvolveConfig` holds every argument (CleanRL style). A run's result
depends only on its own seed: its initial population, its GA generator and the
episode seeds of each generation are all derived from ``(run_seed, generation)``,
so a run gives the same numbers alone, among 450 in lockstep, on a Ray worker,
or resumed from a checkpoint.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from evolution import curriculum, files, selection
from evolution.bounds import MAX_EVOLVE_SEED
from evolution.config import DEFAULT_RECIPE, EvolveConfig
from evolution.evaluate import Evaluator
from evolution.files import METRIC_COLUMNS
from evolution.network import random_genomes
from evolution.selection import GAState
from pursuit_common import schema as S
from pursuit_common.atomic import atomic_savez
from pursuit_env import rng as R

__all__ = ["DEFAULT_RECIPE", "METRIC_COLUMNS", "RESTART_STREAM", "Evolution", "EvolveConfig",
           "derived_seed", "derived_seeds", "restart_seeds"]

CHECKPOINT_VERSION = 1
# Offsets that keep the derived seed streams of a run apart.
_GA_STREAM, _FINAL_STREAM = 1 << 40, 1 << 41
#: Stream offset of the restart seeds (:func:`restart_seeds`).
RESTART_STREAM = 1 << 42
# Checkpoint keys of the selection method's own state (``GAState.extra``).
EXTRA_PREFIX = "method_"


def derived_seeds(run_seeds: np.ndarray, stream: int) -> np.ndarray:
    """A 63-bit seed from ``(run_seed, stream)`` for every run, (R,) int64; pure,
    used for every derived stream."""
    seeds = np.ascontiguousarray(run_seeds, np.int64)
    return (R.seed_runs(seeds, 1, int(stream))[:, 0] >> np.uint64(1)).astype(np.int64)


def derived_seed(run_seed: int, stream: int) -> int:
    """:func:`derived_seeds` of one run."""
    return int(derived_seeds(np.array([int(run_seed)]), stream)[0])


def restart_seeds(seed: int, restarts: int) -> list[int]:
    """The run seed of every restart (``evolution.restarts``): ``[seed, s_1, ..., s_{R-1}]``,
    each in ``0..MAX_EVOLVE_SEED``."""
    return [int(seed)] + [derived_seed(int(seed), RESTART_STREAM + r) % MAX_EVOLVE_SEED
                          for r in range(1, int(restarts))]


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
            Evaluator(s.config, config.network, config.evaluation,
                      s.episodes_per_generation, config.same_episodes, s.capture_bonus)
            for s in self.stages]
        self.evaluator = self.evaluators[-1]
        # The held-out pick's evaluator (:meth:`final_fitness`), built once: its network
        # store is kept between the picks of a run (snapshots and the end).
        self.held_out = Evaluator(self.env, config.network, config.evaluation,
                                  config.final_episodes, True, config.capture_bonus)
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
        seeds = derived_seeds(self._seed_array, g)
        stage = curriculum.stage_at(self.stages, g)
        if g > 0 and stage.index != curriculum.stage_at(self.stages, g - 1).index:
            # A pure function of g, so a resumed run makes the same call.
            self.selection.fitness_changed(self.state)
        asked = self.selection.ask(self.state)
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
        seeds = derived_seeds(self._seed_array, _FINAL_STREAM)
        n_runs, p = self.state.fitness.shape
        asked = np.broadcast_to(np.arange(p), (n_runs, p)).copy()
        return self.held_out(self.state.population, asked, seeds, episodes).fitness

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
        where = f"checkpoint {path}"
        data = S.read_npz(Path(path))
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
