"""MAP-Elites (quality diversity) on a grid of team behaviours, archive by ``ribs``.

Each evaluated genome's behaviour (class evaluation, ``evaluate.Evaluation.behaviour``)
places it in one cell of a :data:`DIMS` grid over two descriptors:

- the **capture rate**, the share of its episodes with a capture, in [0, 1];
- the **mean number of robots adjacent to a prey** per step played, in
  [0, 4] (one prey has four neighbours; a larger value, possible with more
  prey, counts in the top column).

Each cell keeps its *elite*, the best genome by fitness that has landed in
it (a newcomer replaces an elite only with a strictly higher fitness). A
generation evaluates P genomes (the population size): the first generation
the initial random population; from then on a quarter of the slots
re-evaluate elites and the rest are children of elites, each pair bred from
two cells drawn uniformly among the occupied ones by the GA's crossover and
mutation.

Fitness and descriptors are noisy (an encircler's reward per episode is
bimodal), so a single evaluation makes each cell keep its luckiest
newcomer, whose fitness and cell are both too high. So an elite's fitness
and descriptors are the means over all its evaluations: each generation the
elites evaluated the fewest times (up to :data:`MAX_EVALUATIONS`; ties: the
fittest first) are evaluated again, leave their cell and come back as the
new mean, competing in the cell of their mean descriptors.

A team that rides (two robots flanking the fleeing prey: about 1.75 robots
adjacent, no capture) and one that captures in a tenth of its episodes fall
in different cells, so the stepping stones toward encircling that score
below riding keep their own elites.

After each generation ``state.population`` holds the archive's P best elites
by fitness (repeated in order while fewer than P cells are occupied), so the
final pick on held-out episodes chooses among them. The archive logic (cell
of a behaviour, insertion, coverage and QD score) is a ``ribs``
:class:`~ribs.archives.GridArchive` per run; its contents are mirrored in
``state.extra`` (runs on axis 0), and the archives are rebuilt from there
when a checkpoint is resumed, so a run resumes bit-exactly. Every random
draw comes from the run's own generator ``state.rng[r]``.

When the fitness changes (a new curriculum stage), an elite's fitness and
behaviour from the old game say little about the new one: the archive is
emptied and its elites are re-scored, P at a time in order of their old
fitness, in the first generations of the new stage (the rest of those
generations are re-evaluations and children of the new archive, or children
of the old elites while the new archive is empty); each lands in the cell of
its new behaviour with one evaluation.
"""

from __future__ import annotations

import importlib.util

import numpy as np
from numba import njit

from evolution.selection import operators as K
from evolution.selection.base import GAState, Selection, register
from pursuit_env import rng as PK

#: Cells per descriptor: (capture rate, robots adjacent to a prey).
DIMS = (10, 10)
#: The descriptors' ranges; values outside count in the edge cells.
RANGES = ((0.0, 1.0), (0.0, 4.0))
#: The descriptors' columns in ``Evaluation.behaviour`` (``evaluate.BEHAVIOUR_COLUMNS``).
BEHAVIOUR = (1, 2)
#: Evaluations after which an elite is no longer re-evaluated (its fitness and
#: descriptors are then means over this many evaluations).
MAX_EVALUATIONS = 4
INSTALL = "pip install -e '.[qd]'"


def ribs_missing() -> bool:
    """Whether the ``ribs`` library (the ``qd`` extra) is not installed."""
    try:
        return importlib.util.find_spec("ribs") is None
    except ValueError:  # a module present without a spec
        return True


@njit(cache=True)
def _emit(pop, first, pool, cells, n_cells, rng, ops):  # noqa: ANN202
    """Fill ``pop[r, first[r]:]`` with children of pairs drawn from ``pool[r, cells[r, :n_cells[r]]]``."""
    length = pop.shape[2]
    c1 = np.empty(length, np.uint8)
    c2 = np.empty(length, np.uint8)
    for r in range(pop.shape[0]):
        k = first[r]
        while k < pop.shape[1]:
            i1 = cells[r, PK.randint(rng, r, n_cells[r])]
            i2 = cells[r, PK.randint(rng, r, n_cells[r])]
            K.breed(pool, rng, r, i1, i2, ops, c1, c2)
            pop[r, k] = c1
            k += 1
            if k < pop.shape[1]:
                pop[r, k] = c2
                k += 1


@register("map-elites")
class MapElites(Selection):
    """MAP-Elites: a grid archive of elites over (capture rate, robots adjacent), P children a generation.

    ``state.extra`` holds, per run: ``archive_solution`` (C, L) uint8 elites
    by cell, ``archive_objective`` (C,) their mean fitness (NaN: empty cell),
    ``archive_measures`` (C, 2) their mean behaviour, ``archive_evaluations``
    (C,) how many evaluations the means hold, and the re-scoring queue of a
    stage change, ``queue_solution`` (C, L), ``queue_size`` and ``queue_next``.
    """

    needs_class_evaluation = True

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        if ribs_missing():
            raise ValueError(f"method 'map-elites' needs the ribs library (the 'qd' extra): "
                             f"{INSTALL}")
        if population < 2:
            raise ValueError(f"population must be >= 2 for map-elites, got {population}")
        super().__init__(population, operators, network)
        self.cells = int(np.prod(DIMS))
        self._archives: list | None = None
        self._owner: GAState | None = None
        self._generation = -1
        self._measures: np.ndarray | None = None
        # Slots of this generation that re-evaluate elites: run -> (slots, cells).
        self._reevaluated: list[tuple[np.ndarray, np.ndarray]] | None = None

    def reevaluations(self) -> int:
        """Elites re-evaluated per generation: a quarter of the slots (at least one)."""
        return max(1, self.population // 4)

    @classmethod
    def state_bytes(cls, population: int, genome_bits: int) -> int:
        """A run's elites: the mirror, the queue, ribs' own copy and a read of it."""
        return 4 * int(np.prod(DIMS)) * genome_bits

    def state_schema(self, n_runs: int) -> dict:
        """The archive mirror and the re-scoring queue, as :meth:`_init_extra` lays them out."""
        from pursuit_common.schema import Array

        c, length = self.cells, self.network.genome_bits
        return {"archive_solution": Array("uint8", (n_runs, c, length), low=0, high=1),
                "archive_objective": Array("float64", (n_runs, c), nan_ok=True, low=-1e18,
                                           high=1e18),
                "archive_measures": Array("float64", (n_runs, c, 2), nan_ok=True,
                                          low=min(r[0] for r in RANGES),
                                          high=max(r[1] for r in RANGES)),
                "archive_evaluations": Array("int64", (n_runs, c), low=0, high=2**62),
                "queue_solution": Array("uint8", (n_runs, c, length), low=0, high=1),
                "queue_size": Array("int64", (n_runs,), low=0, high=c),
                "queue_next": Array("int64", (n_runs,), low=0, high=c)}

    def check_state(self, extra: dict[str, np.ndarray], generation: int) -> None:
        """An elite has all of objective, descriptors and evaluations, an empty cell none;
        the queue's read position is within it."""
        if not extra:
            return
        empty = np.isnan(extra["archive_objective"])
        if (np.isnan(extra["archive_measures"]).any(axis=2) != empty).any():
            raise ValueError("method_archive_measures must be NaN exactly in the empty cells")
        if (extra["archive_evaluations"][~empty] < 1).any() or \
                (extra["archive_evaluations"][empty] != 0).any():
            raise ValueError("method_archive_evaluations must be >= 1 in a full cell, 0 in an "
                             "empty one")
        if (extra["queue_next"] > extra["queue_size"]).any():
            raise ValueError("method_queue_next must not pass method_queue_size")
        if generation > 0 and (empty.all(axis=1) & (extra["queue_size"] == 0)).any():
            raise ValueError("method_archive_objective: a run's archive and queue are both empty")

    def finite_fitness_slots(self, generation: int) -> slice | None:
        """After a generation the population is the archive's elites, with their fitness."""
        return slice(None) if generation > 0 else None

    # -- the ribs archives and their mirror in state.extra ----------------------
    def new_archive(self, length: int):  # noqa: ANN201 - a ribs GridArchive
        """An empty ``ribs`` grid archive for genomes of ``length`` bits."""
        from ribs.archives import GridArchive

        # seed only feeds ribs' own sampling, which is never used (emission is ours).
        return GridArchive(solution_dim=length, dims=DIMS, ranges=RANGES, seed=0,
                           solution_dtype=np.uint8, objective_dtype=np.float64,
                           measures_dtype=np.float64,
                           extra_fields={"evaluations": ((), np.int64)})

    def _init_extra(self, state: GAState) -> None:
        n_runs, _, length = state.population.shape
        c = self.cells
        state.extra.update(
            archive_solution=np.zeros((n_runs, c, length), np.uint8),
            archive_objective=np.full((n_runs, c), np.nan),
            archive_measures=np.full((n_runs, c, 2), np.nan),
            archive_evaluations=np.zeros((n_runs, c), np.int64),
            queue_solution=np.zeros((n_runs, c, length), np.uint8),
            queue_size=np.zeros(n_runs, np.int64),
            queue_next=np.zeros(n_runs, np.int64))

    def archives(self, state: GAState) -> list:
        """The runs' ``ribs`` archives, rebuilt from ``state.extra`` when they are not
        those of ``state`` at its generation (a resumed checkpoint, a new state)."""
        if "archive_objective" not in state.extra:
            self._init_extra(state)
        if (self._archives is not None and self._owner is state
                and self._generation == state.generation):
            return self._archives
        self._archives = []
        for r in range(state.population.shape[0]):
            self._archives.append(self.new_archive(state.population.shape[2]))
            self._restore(state, r)
        self._owner, self._generation = state, state.generation
        return self._archives

    def _restore(self, state: GAState, r: int) -> None:
        """Make run ``r``'s archive hold exactly the elites of its mirror."""
        x, a = state.extra, self._archives[r]
        a.clear()
        full = ~np.isnan(x["archive_objective"][r])
        if full.any():  # one elite per cell, each in the cell of its own descriptors
            a.add(x["archive_solution"][r, full], x["archive_objective"][r, full],
                  x["archive_measures"][r, full], evaluations=x["archive_evaluations"][r, full])

    def _mirror(self, state: GAState, r: int) -> None:
        """Copy run ``r``'s archive into ``state.extra``."""
        d = self._archives[r].data()
        x = state.extra
        x["archive_objective"][r] = np.nan
        x["archive_measures"][r] = np.nan
        x["archive_evaluations"][r] = 0
        idx = d["index"]
        x["archive_solution"][r, idx] = d["solution"]
        x["archive_objective"][r, idx] = d["objective"]
        x["archive_measures"][r, idx] = d["measures"]
        x["archive_evaluations"][r, idx] = d["evaluations"]

    # -- ask / tell -----------------------------------------------------------------
    def ask(self, state: GAState) -> np.ndarray:
        """All P slots, filled with what this generation evaluates (see the module docstring)."""
        self.archives(state)
        x = state.extra
        n_runs, p = state.fitness.shape
        slots = np.broadcast_to(np.arange(p), (n_runs, p)).copy()
        full = ~np.isnan(x["archive_objective"])
        n_queued = np.minimum(x["queue_size"] - x["queue_next"], p)
        self._reevaluated = None
        if not full.any() and not n_queued.any():
            return slots  # the first generation: the initial population as it is
        self._reevaluated = []
        first = np.zeros(n_runs, np.int64)
        cells = np.zeros((n_runs, self.cells), np.int64)
        n_cells = np.zeros(n_runs, np.int64)
        empty = ~full.any(axis=1)
        for r in range(n_runs):
            q = int(n_queued[r])
            if q:  # re-score the old elites first, best first
                nxt = int(x["queue_next"][r])
                state.population[r, :q] = x["queue_solution"][r, nxt : nxt + q]
            # Re-evaluate the least evaluated elites (ties: the fittest, then the lower cell).
            obj, n_ev = x["archive_objective"][r], x["archive_evaluations"][r]
            due = np.flatnonzero(full[r] & (n_ev < MAX_EVALUATIONS))
            due = due[np.lexsort((-obj[due], n_ev[due]))][: max(0, min(self.reevaluations(),
                                                                        p - q))]
            state.population[r, q : q + len(due)] = x["archive_solution"][r, due]
            self._reevaluated.append((np.arange(q, q + len(due)), due))
            q += len(due)
            # Parents: the archive's elites, or the old ones while the new archive is empty.
            parents = np.arange(int(x["queue_size"][r])) if empty[r] else np.flatnonzero(full[r])
            first[r] = q if len(parents) else p
            cells[r, : len(parents)] = parents
            n_cells[r] = len(parents)
        pool = x["archive_solution"]
        if empty.any():
            pool = np.where(empty[:, None, None], x["queue_solution"], pool)
        _emit(state.population, first, pool, cells, n_cells, state.rng,
              self.operators.kernel_args())
        return slots

    def score(self, state: GAState, asked: np.ndarray, evaluation) -> np.ndarray:  # noqa: ANN001
        """The fitness; keeps the asked genomes' descriptors for :meth:`tell`."""
        if evaluation.behaviour is None:
            raise ValueError("method 'map-elites' needs evaluation 'class' (per-genome behaviour)")
        self._measures = evaluation.behaviour[:, :, list(BEHAVIOUR)]
        return evaluation.fitness

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray,
             measures: np.ndarray | None = None) -> None:
        """Insert the asked genomes into the archive by their descriptors and fitness,
        then make the population the archive's P best elites; in place.

        ``measures`` (R, K, 2): the descriptors (default: those :meth:`score` kept).
        """
        if measures is None:
            if self._measures is None:
                raise ValueError("map-elites tell needs the descriptors: pass measures or "
                                 "call score first")
            measures = self._measures
        self._measures = None
        measures = np.asarray(measures, np.float64)
        fitness = np.asarray(fitness, np.float64)
        if measures.shape != (*asked.shape, 2) or fitness.shape != asked.shape:
            raise ValueError(f"map-elites tell needs fitness {asked.shape} and measures "
                             f"{(*asked.shape, 2)}, got {fitness.shape} and {measures.shape}")
        if not (np.isfinite(fitness).all() and np.isfinite(measures).all()):
            raise ValueError("map-elites tell needs finite fitness and descriptors")
        archives = self.archives(state)
        x = state.extra
        p = state.fitness.shape[1]
        reevaluated, self._reevaluated = self._reevaluated, None
        for r, a in enumerate(archives):
            fit, meas = fitness[r].copy(), measures[r].copy()
            counts = np.ones(len(fit), np.int64)
            if reevaluated is not None and len(reevaluated[r][1]):
                # A re-evaluated elite leaves its cell and comes back as the mean of all
                # its evaluations, competing in the cell of its mean descriptors.
                j, c = reevaluated[r]
                n = x["archive_evaluations"][r, c]
                fit[j] = (n * x["archive_objective"][r, c] + fit[j]) / (n + 1)
                meas[j] = (n[:, None] * x["archive_measures"][r, c] + meas[j]) / (n[:, None] + 1)
                counts[j] = n + 1
                x["archive_objective"][r, c] = np.nan
                self._restore(state, r)
            a.add(state.population[r, asked[r]], fit, meas, evaluations=counts)
            self._mirror(state, r)
            self._fill_population(state, r)
        x["queue_next"] += np.minimum(x["queue_size"] - x["queue_next"], p)
        state.generation += 1
        self._generation = state.generation

    def _fill_population(self, state: GAState, r: int) -> None:
        """Run ``r``'s population: the archive's P best elites (ties: lower cell), cycled."""
        obj = state.extra["archive_objective"][r]
        occupied = np.flatnonzero(~np.isnan(obj))
        order = occupied[np.argsort(-obj[occupied], kind="stable")]
        pick = order[np.arange(state.fitness.shape[1]) % len(order)]
        state.population[r] = state.extra["archive_solution"][r, pick]
        state.fitness[r] = obj[pick]

    def fitness_changed(self, state: GAState) -> None:
        """Queue every elite for re-scoring (best first) and empty the archive."""
        archives = self.archives(state)
        x = state.extra
        for r, a in enumerate(archives):
            obj = x["archive_objective"][r]
            occupied = np.flatnonzero(~np.isnan(obj))
            order = occupied[np.argsort(-obj[occupied], kind="stable")]
            x["queue_solution"][r, : len(order)] = x["archive_solution"][r, order]
            x["queue_size"][r], x["queue_next"][r] = len(order), 0
            a.clear()
            x["archive_objective"][r] = np.nan
            x["archive_measures"][r] = np.nan
            x["archive_evaluations"][r] = 0

    def summary(self, state: GAState) -> dict:
        """Per run: cells occupied, coverage, QD score (sum of elite fitness) and best fitness."""
        stats = [a.stats for a in self.archives(state)]
        return {"archive_cells": int(self.cells), "dims": list(DIMS),
                "ranges": [list(x) for x in RANGES],
                "elites": [int(s.num_elites) for s in stats],
                "coverage": [float(s.coverage) for s in stats],
                "qd_score": [float(s.qd_score) for s in stats],
                "mean_evaluations": [
                    float(x[~np.isnan(o)].mean()) if (~np.isnan(o)).any() else 0.0
                    for x, o in zip(state.extra["archive_evaluations"],
                                    state.extra["archive_objective"])],
                "best": [float(s.obj_max) if s.num_elites else None for s in stats]}
