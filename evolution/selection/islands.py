"""Islands: several 2-D-area populations evolving side by side, with rare migration.

The population is cut into islands of 20 genomes (slots ``20 i .. 20 i + 19``),
each a 5 x 4 torus run by the ``tournament-2d`` rules: every generation plays
one tournament on every island. Every :data:`MIGRATE_EVERY` generations the
best genome of island ``i`` (by its last fitness) replaces the worst genome of
island ``i + 1`` (a ring). Islands rarely mix, so a lineage that has left the
riding optimum is not swept away by riders elsewhere; migration lets the best
lineage spread slowly. A generation costs one tournament per island.
"""

from __future__ import annotations

import numpy as np

from evolution.selection import operators as K
from evolution.selection.base import GAState, Selection, register
from evolution.selection.tournament_2d import _draw, torus_shape

ISLAND = 20
MIGRATE_EVERY = 250


@register("islands")
class Islands(Selection):
    """``population // 20`` islands of ``tournament-2d``, ring migration every 250 generations."""

    cli_defaults = {"population": 2 * ISLAND}  # the fewest islands that migrate

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        if population % ISLAND or population < 2 * ISLAND:
            raise ValueError(f"islands needs a population that is a multiple of {ISLAND} and at "
                             f"least {2 * ISLAND} (e.g. 40, 60, 80), got {population}")
        super().__init__(population, operators, network)
        self.n_islands = population // ISLAND
        self.shape = torus_shape(ISLAND)

    @classmethod
    def evaluated_per_generation(cls, population: int) -> int:
        """One tournament (16 genomes) on every island."""
        return 16 * (population // ISLAND)

    def ask(self, state: GAState) -> np.ndarray:
        """(R, 16 * islands): the four groups of every island's tournament, island-major."""
        n_runs = state.population.shape[0]
        out = np.empty((n_runs, self.n_islands, 4, 4), np.int64)
        for i in range(self.n_islands):
            g = np.empty((n_runs, 4, 4), np.int64)
            _draw(state.rng, self.shape[0], self.shape[1], g)
            out[:, i] = g + ISLAND * i
        return out.reshape(n_runs, -1)

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Run every island's tournament, then migrate on schedule; in place."""
        n_runs = asked.shape[0]
        groups = asked.reshape(n_runs, self.n_islands, 4, 4)
        fit = fitness.reshape(n_runs, self.n_islands, 4, 4)
        np.put_along_axis(state.fitness, asked, fitness, axis=1)
        rows = np.arange(n_runs)
        chosen = np.empty((n_runs, 4), np.int64)
        for i in range(self.n_islands):
            K.tournament_replace(state.population, np.ascontiguousarray(groups[:, i]),
                                 np.ascontiguousarray(fit[:, i]), state.rng,
                                 self.operators.kernel_args(), chosen)
            state.fitness[rows, chosen[:, 2]] = np.nan
            state.fitness[rows, chosen[:, 3]] = np.nan
        state.generation += 1
        if state.generation % MIGRATE_EVERY == 0:
            migrate(state, self.n_islands)


def migrate(state: GAState, n_islands: int) -> None:
    """Copy each island's best genome over the next island's worst (a ring); in place.

    Fitness never measured (NaN) counts as worst for both choices.
    """
    n_runs = state.population.shape[0]
    fit = np.where(np.isnan(state.fitness), -np.inf, state.fitness).reshape(n_runs, n_islands,
                                                                           ISLAND)
    best = fit.argmax(axis=2) + ISLAND * np.arange(n_islands)
    worst = fit.argmin(axis=2) + ISLAND * np.arange(n_islands)
    for r in range(n_runs):
        genomes = state.population[r, best[r]].copy()
        values = state.fitness[r, best[r]].copy()
        for i in range(n_islands):
            j = (i + 1) % n_islands
            state.population[r, worst[r, j]] = genomes[i]
            state.fitness[r, worst[r, j]] = values[i]
