"""Hybrid: the 2-D tournament evolves topology and weights, then CMA-ES tunes the weights.

A run has three phases; the curriculum's first change of fitness
(``Selection.fitness_changed``) starts the schedule:

1. **GA** (up to the first change of fitness and :attr:`Hybrid.ga_after_change`
   generations beyond it, :data:`GA_AFTER_CHANGE` = 2000: with the ``encircle``
   curriculum its first stage and 2000 generations of the run's own game):
   ``tournament-2d`` exactly, on the paper's descriptor-encoded genomes, so
   topology and weights evolve together.
2. **Pick** (the next generation): the :data:`CANDIDATES` genomes of highest
   last-measured fitness are evaluated again; the best of them (ties: the one
   that ranked higher before) is the run's *base* genome.
3. **CMA-ES** (the rest of the run): the topology of the base genome is fixed
   (every descriptor keeps its ``from`` and ``to`` fields) and Hansen's CMA-ES
   (:class:`evolution.selection.cmaes.Strategy`, the implementation ``cmaes``
   uses) searches the ``n_descriptors`` weight fields, in field units, from the
   base genome's own weights: candidate ``x`` is the base genome with descriptor
   ``i``'s weight field set to ``clip(round(x_i), -31, 31)``. Descriptors that
   decode to no live edge make dimensions the fitness cannot see; a small rank
   penalty on components beyond +-31 (:data:`BOUND_PENALTY`) keeps them near the
   field. C is decomposed every ``purecma`` lazy gap (6 updates at n = 100).

Each generation of every phase evaluates :data:`CANDIDATES` = 16 genomes, a
tournament's 16, so the hybrid plays the same episodes as ``tournament-2d``.
The population keeps its shape: in the CMA-ES phase slots ``0..15`` hold the
generation's candidates (after ``tell``, in the strategy's ranking, with their
fitness), slot 16 the genome of the mean, slot 17 the base genome and slots
18.. the best candidates of the generation before, so the final pick on
held-out episodes chooses between the mean, recent samples and the evolved
genome the search started from.

Without a curriculum the fitness never changes and the run is ``tournament-2d``
throughout. All state (the phase, the GA generations left, the base genomes,
the search distribution) is in ``GAState.extra`` with the runs on axis 0, so a
run resumes bit-exactly in every phase."""

from __future__ import annotations

import numpy as np

from evolution import layout as K
from evolution.selection.base import GAState, register
from evolution.selection.cmaes import Strategy, write_weights
from evolution.selection.tournament_2d import AreaTournament

#: Genomes evaluated per generation in every phase (a tournament's four groups of four).
CANDIDATES = 16
#: Step size of the CMA-ES phase at its start, in weight-field units: a tenth of the
#: field's range, a local search around the evolved weights.
SIGMA0 = 3.0
#: Rank penalty per squared field unit beyond +-31. Evolved weights often sit near
#: the field's ends, so ``cmaes``'s 1.0 would outweigh fitness differences of a few
#: points there; 0.05 still pulls back a mean that drifts 10 units out (5 points).
BOUND_PENALTY = 0.05
#: Generations the tournament goes on for after the first change of fitness (in the
#: run's own game, with the ``encircle`` curriculum) before the pick: the paper's game
#: needs new topology that CMA-ES on a fixed one does not find (started at the change
#: itself, CMA-ES stayed near 30 team reward on half the restarts of a pilot).
GA_AFTER_CHANGE = 2000
#: The phases (``GAState.extra["hybrid_phase"]``).
GA, PICK, CMA = 0, 1, 2
PHASES = ("tournament", "pick", "cmaes")


def weight_bits(n_descriptors: int) -> np.ndarray:
    """(n, 6) genome indices of every descriptor's weight field: the sign bit, then
    the 5 magnitude bits, big-endian."""
    return (np.arange(n_descriptors)[:, None] * K.DESCRIPTOR_BITS + 2 * K.FIELD_BITS
            + np.arange(K.WEIGHT_BITS))


def read_weights(genomes: np.ndarray, bits: np.ndarray) -> np.ndarray:
    """The signed weight fields (..., n), in -31..31, of ``genomes`` (..., L)."""
    f = genomes[..., bits].astype(np.int64)
    mag = f[..., 1:] @ (1 << np.arange(K.WEIGHT_BITS - 2, -1, -1))
    return np.where(f[..., 0] == 1, -mag, mag)


@register("hybrid")
class Hybrid(AreaTournament):
    """``tournament-2d`` until the fitness changes, then CMA-ES on the best genome's weights."""

    needs_class_evaluation = True  # a candidate drives the whole team
    remembers_fitness = False  # the CMA-ES phase puts new candidates in the slots
    #: GA generations after the first change of fitness (:data:`GA_AFTER_CHANGE`).
    ga_after_change: int = GA_AFTER_CHANGE

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        super().__init__(population, operators, network)
        if population < CANDIDATES + 2:
            raise ValueError(f"population must be >= {CANDIDATES + 2} for hybrid (its "
                             f"{CANDIDATES} candidates, the mean and the base genome), "
                             f"got {population}")
        self.bits = weight_bits(self.network.n_descriptors)
        self.n = len(self.bits)
        gap = Strategy(self.n, CANDIDATES).params.lazy_gap
        self.strategy = Strategy(self.n, CANDIDATES, eigen_every=gap,
                                 bound_penalty=BOUND_PENALTY)

    # -- state -----------------------------------------------------------------
    def state_schema(self, n_runs: int) -> dict:
        """The phase, the base genomes and the search distribution of every run."""
        from pursuit_common.schema import Array

        return {"hybrid_phase": Array("int64", (n_runs,), low=GA, high=CMA),
                "hybrid_left": Array("int64", (n_runs,), low=-1, high=2**62),
                "hybrid_base": Array("uint8", (n_runs, self.network.genome_bits), low=0, high=1),
                **self.strategy.schema(n_runs)}

    def check_state(self, extra: dict[str, np.ndarray], generation: int) -> None:
        """The runs of a lockstep batch are in one phase; the GA phase starts the run."""
        phase, left = extra.get("hybrid_phase"), extra.get("hybrid_left")
        if phase is None or left is None:
            return
        for name, v in (("hybrid_phase", phase), ("hybrid_left", left)):
            if len(set(v.tolist())) > 1:
                raise ValueError(f"{name} differs between the runs ({v.tolist()}); "
                                 "lockstep runs share one schedule")
        if generation == 0 and (int(phase[0]) != GA or int(left[0]) != -1):
            raise ValueError(f"hybrid_phase is {int(phase[0])} and hybrid_left {int(left[0])} "
                             f"at generation 0, must be {GA} and -1")
        if int(phase[0]) != GA and int(left[0]) != 0:
            raise ValueError(f"hybrid_left is {int(left[0])} after the GA phase, must be 0")

    def _ensure(self, state: GAState) -> None:
        if "hybrid_phase" in state.extra:
            return
        n_runs = state.population.shape[0]
        state.extra["hybrid_phase"] = np.full(n_runs, GA, np.int64)
        # -1: the fitness has not changed yet; then the GA generations left.
        state.extra["hybrid_left"] = np.full(n_runs, -1, np.int64)
        state.extra["hybrid_base"] = np.zeros((n_runs, self.network.genome_bits), np.uint8)
        self.strategy.init(state.extra, np.zeros((n_runs, self.n)), SIGMA0)

    def phase(self, state: GAState) -> int:
        """The runs' phase: :data:`GA`, :data:`PICK` or :data:`CMA`."""
        self._ensure(state)
        return int(state.extra["hybrid_phase"][0])

    def fitness_changed(self, state: GAState) -> None:
        """The first change of fitness starts the count of :attr:`ga_after_change` GA
        generations; the generation after them picks the base."""
        if self.phase(state) == GA and int(state.extra["hybrid_left"][0]) == -1:
            state.extra["hybrid_left"][:] = self.ga_after_change
            if self.ga_after_change == 0:
                state.extra["hybrid_phase"][:] = PICK

    # -- ask / tell --------------------------------------------------------------
    def ask(self, state: GAState) -> np.ndarray:
        """GA: the tournament's 16 slots. Pick: the 16 slots of highest fitness (NaN last).
        CMA-ES: 16 fresh candidates, written into slots 0..15."""
        phase = self.phase(state)
        if phase == GA:
            return super().ask(state)
        if phase == PICK:
            f = np.where(np.isnan(state.fitness), -np.inf, state.fitness)
            return np.argsort(-f, axis=1, kind="stable")[:, :CANDIDATES]
        keep = self.population - CANDIDATES - 2
        state.population[:, CANDIDATES + 2:] = state.population[:, :keep]
        state.fitness[:, CANDIDATES + 2:] = state.fitness[:, :keep]
        x = self.strategy.draw(state.extra, state.rng)
        base = state.extra["hybrid_base"][:, None, :]
        state.population[:, :CANDIDATES] = write_weights(x, base, self.bits)
        state.fitness[:, :CANDIDATES] = np.nan
        n_runs = state.population.shape[0]
        return np.broadcast_to(np.arange(CANDIDATES), (n_runs, CANDIDATES)).copy()

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """GA: the tournament's breeding. Pick: the best asked genome becomes the base
        and the search starts from its weights. CMA-ES: the strategy's update; in place."""
        phase = self.phase(state)
        if phase == GA:
            super().tell(state, asked, fitness)
            left = state.extra["hybrid_left"]
            if int(left[0]) > 0:
                left -= 1
                if int(left[0]) == 0:
                    state.extra["hybrid_phase"][:] = PICK
            return
        n_runs, rows = asked.shape[0], np.arange(asked.shape[0])[:, None]
        if phase == PICK:
            fitness = np.where(np.isnan(fitness), -np.inf, fitness)
            order = np.argsort(-fitness, axis=1, kind="stable")
            slots = np.take_along_axis(asked, order, axis=1)
            ranked = np.take_along_axis(fitness, order, axis=1)
            genomes = state.population[rows, slots]
            base = genomes[:, 0].copy()
            state.population[:, :CANDIDATES] = genomes
            state.fitness[:, :CANDIDATES] = np.where(np.isfinite(ranked), ranked, np.nan)
            state.extra["hybrid_base"] = base
            mean = read_weights(base, self.bits).astype(np.float64)
            self.strategy.init(state.extra, mean, SIGMA0)
            state.population[:, CANDIDATES] = write_weights(mean, base, self.bits)
            state.fitness[:, CANDIDATES] = np.nan
            state.population[:, CANDIDATES + 1] = base
            state.fitness[:, CANDIDATES + 1] = state.fitness[:, 0]
            state.extra["hybrid_phase"][:] = CMA
        else:
            score = np.empty((n_runs, CANDIDATES))
            np.put_along_axis(score, asked, fitness, axis=1)
            mean, order = self.strategy.update(state.extra, score)
            state.population[:, :CANDIDATES] = state.population[rows, order]
            state.fitness[:, :CANDIDATES] = score[rows, order]
            base = state.extra["hybrid_base"]
            state.population[:, CANDIDATES] = write_weights(mean, base, self.bits)
            state.fitness[:, CANDIDATES] = np.nan
        state.generation += 1

    def summary(self, state: GAState) -> dict:
        """The phase the run ended in and, per run, the CMA-ES step size (field units)."""
        if "hybrid_phase" not in state.extra:
            return {}
        out = {"phase": PHASES[self.phase(state)]}
        if self.phase(state) == CMA:
            out["cma_sigma"] = [float(s) for s in state.extra["cma_sigma"]]
        return out
