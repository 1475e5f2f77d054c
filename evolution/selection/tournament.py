"""Tournament competition (steady state), shared by the group-selection methods.

Four disjoint groups of four are formed; the best of groups 1 and 2 are the
parents; the worst of groups 3 and 4 are removed and the two offspring take
their slots. Parents and offspring coexist. Subclasses only choose the groups.

A genome outlives many tournaments, and 16 of the 20 slots meet one every
generation, so with ``fitness_memory = "lifetime"`` the groups compare each
genome's mean over every evaluation since it was born (or since the fitness last
changed, a curriculum's new stage): a long-lived genome is judged on hundreds of
episodes for the price of one generation's, where ``"last"`` (the paper) judges it
on the latest evaluation alone. The counts are the method's own state
(``GAState.extra["fitness_count"]``), so a run resumes bit-exactly.
"""

from __future__ import annotations

import numpy as np

from evolution.selection import operators as K
from evolution.selection.base import GAState, Selection

#: ``GAState.extra`` key of the evaluations behind each slot's lifetime fitness.
COUNT = "fitness_count"


class Tournament(Selection):
    """Base of the tournament methods; subclasses implement :meth:`groups`."""

    remembers_fitness = True

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        if population < 16:
            raise ValueError(f"population must be >= 16 for tournaments (four groups of four), "
                             f"got {population}")
        super().__init__(population, operators, network)

    @classmethod
    def evaluated_per_generation(cls, population: int) -> int:
        """A tournament evaluates its four groups of four."""
        return 16

    def groups(self, state: GAState) -> np.ndarray:
        """(R, 4, 4) slots: groups 0, 1 give the parents, 2, 3 the losers."""
        raise NotImplementedError

    def ask(self, state: GAState) -> np.ndarray:
        """The 16 slots of the four groups, (R, 16), group-major."""
        self._groups = self.groups(state)
        return self._groups.reshape(len(self._groups), 16)

    def state_schema(self, n_runs: int) -> dict:
        """With lifetime fitness: the evaluations behind each slot's fitness."""
        if self.fitness_memory != "lifetime":
            return {}
        from pursuit_common.schema import Array

        return {COUNT: Array("int64", (n_runs, self.population), low=0, high=2**62)}

    def fitness_changed(self, state: GAState) -> None:
        """A new fitness: lifetime means start again."""
        if COUNT in state.extra:
            state.extra[COUNT][:] = 0

    def lifetime(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> np.ndarray:
        """The asked genomes' mean fitness over their evaluations, this one included
        (R, 16); counts the evaluation."""
        n_runs = state.population.shape[0]
        if COUNT not in state.extra:
            state.extra[COUNT] = np.zeros((n_runs, self.population), np.int64)
        count = state.extra[COUNT]
        rows = np.arange(n_runs)[:, None]
        n = count[rows, asked]
        before = np.where(n > 0, state.fitness[rows, asked], 0.0)
        count[rows, asked] = n + 1
        return (before * n + fitness) / (n + 1)

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Pick parents and losers, breed, replace the losers, in place."""
        if self.fitness_memory == "lifetime":
            fitness = self.lifetime(state, asked, fitness)
        groups = asked.reshape(-1, 4, 4)
        chosen = np.empty((len(groups), 4), np.int64)
        np.put_along_axis(state.fitness, asked, fitness, axis=1)
        K.tournament_replace(state.population, groups, fitness.reshape(-1, 4, 4), state.rng,
                             self.operators.kernel_args(), chosen)
        rows = np.arange(len(groups))
        for loser in (2, 3):  # the offspring's slots: not yet evaluated
            state.fitness[rows, chosen[:, loser]] = np.nan
            if COUNT in state.extra:
                state.extra[COUNT][rows, chosen[:, loser]] = 0
        self.last_chosen = chosen
        state.generation += 1
