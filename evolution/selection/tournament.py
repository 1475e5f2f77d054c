"""Tournament competition (steady state), shared by the group-selection methods.

Four disjoint groups of four are formed; the best of groups 1 and 2 are the
parents; the worst of groups 3 and 4 are removed and the two offspring take
their slots. Parents and offspring coexist. Subclasses only choose the groups.
"""

from __future__ import annotations

import numpy as np

from evolution.selection import operators as K
from evolution.selection.base import GAState, Selection


class Tournament(Selection):
    """Base of the tournament methods; subclasses implement :meth:`groups`."""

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

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Pick parents and losers, breed, replace the losers, in place."""
        groups = asked.reshape(-1, 4, 4)
        chosen = np.empty((len(groups), 4), np.int64)
        np.put_along_axis(state.fitness, asked, fitness, axis=1)
        K.tournament_replace(state.population, groups, fitness.reshape(-1, 4, 4), state.rng,
                             self.operators.kernel_args(), chosen)
        rows = np.arange(len(groups))
        state.fitness[rows, chosen[:, 2]] = np.nan
        state.fitness[rows, chosen[:, 3]] = np.nan
        self.last_chosen = chosen
        state.generation += 1
