"""Total competition: every genome is evaluated; the next generation is bred
by roulette-wheel selection on fitness, and the best passes unchanged (elitism).
"""

from __future__ import annotations

import numpy as np

from evolution.selection import operators as K
from evolution.selection.base import GAState, Selection, register


@register("total")
class TotalCompetition(Selection):
    """Generational GA with roulette wheel and elitism (slot 0 holds the elite)."""

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        if population < 2:
            raise ValueError(f"population must be >= 2 for total competition, got {population}")
        super().__init__(population, operators, network)

    def finite_fitness_slots(self, generation: int) -> slice | None:
        """The elite's fitness (slot 0) is known after the first generation."""
        return slice(0, 1) if generation > 0 else None

    def ask(self, state: GAState) -> np.ndarray:
        """All P slots."""
        n_runs = state.population.shape[0]
        return np.broadcast_to(np.arange(self.population), (n_runs, self.population)).copy()

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Replace the whole population by its offspring (elite kept in slot 0)."""
        full = np.empty_like(state.fitness)
        np.put_along_axis(full, asked, fitness, axis=1)
        elite = full.max(axis=1)
        K.total_generation(state.population, full, state.rng, self.operators.kernel_args())
        state.fitness[:] = np.nan
        state.fitness[:, 0] = elite
        state.generation += 1
