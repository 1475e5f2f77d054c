"""The selection interface and the GA state it works on."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from evolution.network import NetworkSpec
from evolution.selection.operators import KernelOperators
from pursuit_common import options
from pursuit_common.options import option

MUTATION_UNITS = ("bit", "descriptor")
CROSSOVER_POINTS = ("bit", "descriptor")

registry: dict[str, type[Selection]] = {}


def _rate(text: str) -> float:
    """The flags' type of a rate: a number in [0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {v}")
    return v


def register(name: str):  # noqa: ANN201 - decorator
    """Class decorator: make a :class:`Selection` available under ``name``."""

    def deco(cls: type[Selection]) -> type[Selection]:
        cls.name = name
        registry[name] = cls
        return cls

    return deco


@dataclass(frozen=True)
class Operators:
    """Crossover and mutation settings.

    Attributes:
        crossover_rate: probability ``cp`` that two parents are crossed (else copied).
        mutation_rate: ``mp`` per unit.
        mutation_unit: ``"bit"`` (each bit flips with ``mp``) or ``"descriptor"``
            (each descriptor is hit with ``mp``; one of its bits flips).
        crossover_points: ``"bit"`` (cut anywhere) or ``"descriptor"`` (cut only
            between descriptors).
    """

    crossover_rate: float = option(0.6, type=_rate, help="cp", paper=0.6)
    # per descriptor: the study's choice (docs/study.md); the paper's is 0.03 per bit
    mutation_rate: float = option(0.05, type=_rate, help="mp per unit", paper=0.03)
    mutation_unit: str = option("descriptor", choices=MUTATION_UNITS, paper="bit")
    crossover_points: str = option("bit", choices=CROSSOVER_POINTS)

    def __post_init__(self) -> None:
        for name in ("crossover_rate", "mutation_rate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a number in [0, 1], got {v!r}")
        options.check(self)

    def kernel_args(self) -> KernelOperators:
        """The :class:`~evolution.selection.operators.KernelOperators` bundle the compiled
        operators take."""
        return KernelOperators(float(self.crossover_rate), float(self.mutation_rate),
                               self.crossover_points == "descriptor",
                               self.mutation_unit == "descriptor")


@dataclass
class GAState:
    """The evolving state of R lockstep runs.

    Attributes:
        population: (R, P, L) uint8 genomes.
        fitness: (R, P) each genome's fitness when last evaluated (NaN: never).
        rng: (R,) uint64 per-run SplitMix64 generator states.
        generation: generations (tournaments) completed.
        extra: a method's own state between generations (an archive, a search
            distribution), name -> array with the runs on axis 0; checkpoints
            save and restore it, so a method that keeps all its state here
            resumes bit-exactly.
    """

    population: np.ndarray
    fitness: np.ndarray
    rng: np.ndarray
    generation: int = 0
    extra: dict[str, np.ndarray] = field(default_factory=dict)


#: ``pursuit evolve``'s recipe values for a method that selects on a genome's latest
#: evaluation (``remembers_fitness`` false), over the default recipe's: one generation's
#: episodes are all a genome is judged on, so 20 of them, over 6,000 generations of the
#: paper's fitness. The default recipe's 10 episodes over 9,000 generations with a capture
#: bonus lean on lifetime fitness, which averages a genome over its whole life.
LAST_FITNESS_RECIPE: dict[str, Any] = {"fitness_memory": "last", "generations": 6000,
                                       "episodes_per_generation": 20, "capture_bonus": 0.0}


class Selection:
    """A selection method: ``ask`` which slots to evaluate, ``tell`` their fitness.

    Args:
        population: genomes per run.
        operators: crossover / mutation settings (the GA methods' breeding).
        network: the genome-to-network rules, for methods that write genomes
            themselves (default: ``NetworkSpec()``).
    """

    name: ClassVar[str] = ""
    #: The method reads per-genome behaviour, which only ``class`` evaluation gives.
    needs_class_evaluation: ClassVar[bool] = False
    #: ``pursuit evolve``'s defaults for this method over ``EvolveConfig``'s (field -> value).
    cli_defaults: ClassVar[dict[str, Any]] = {}
    #: Why the method does not use the breeding operators (``Operators``); empty: it does.
    #: ``pursuit evolve`` then refuses their flags with this reason.
    ignores_operators: ClassVar[str] = ""
    #: The method can select on a genome's lifetime fitness (``fitness_memory =
    #: "lifetime"``): a slot's fitness always belongs to the genome in it.
    remembers_fitness: ClassVar[bool] = False
    #: ``"last"``: a genome's fitness is its latest evaluation; ``"lifetime"``: the mean
    #: of all its evaluations since it was born or the fitness last changed. Set by
    #: :func:`evolution.selection.make`.
    fitness_memory: str = "last"

    def __init__(self, population: int, operators: Operators,
                 network: NetworkSpec | None = None) -> None:
        self.population = population
        self.operators = operators
        self.network = network if network is not None else NetworkSpec()

    @classmethod
    def command_defaults(cls, paper: bool = False) -> dict[str, Any]:
        """``pursuit evolve``'s defaults for this method: :attr:`cli_defaults`, over
        :data:`LAST_FITNESS_RECIPE` for a method that cannot select on lifetime fitness
        (not under ``--paper``, whose values are the paper's)."""
        recipe = {} if paper or cls.remembers_fitness else LAST_FITNESS_RECIPE
        return {**recipe, **cls.cli_defaults}

    @classmethod
    def evaluated_per_generation(cls, population: int) -> int:
        """Genomes evaluated per generation (a steady-state tournament: its 16)."""
        return population

    @classmethod
    def default_generations(cls, generations: int, population: int) -> int:
        """The generations ``pursuit evolve`` runs for a default of ``generations``
        (counted in tournaments, and each curriculum stage's too) when none is typed;
        a method that evaluates more genomes a generation may scale it to the same
        episode budget. Default: unchanged."""
        return generations

    @classmethod
    def state_bytes(cls, population: int, genome_bits: int) -> int:
        """Bytes of one run's own state beyond the population (an archive); default none."""
        return 0

    def state_schema(self, n_runs: int) -> dict:
        """The arrays of this method's own state in ``GAState.extra`` (name ->
        ``pursuit_common.schema.Array``), checked on resume; default none."""
        return {}

    def check_state(self, extra: dict[str, np.ndarray], generation: int) -> None:
        """Cross-field checks of a resumed ``extra`` (ValueError naming the field); default none."""

    def finite_fitness_slots(self, generation: int) -> slice | None:
        """Population slots whose fitness is never NaN after ``generation`` generations
        (NaN marks a genome not yet evaluated); default: any slot may be NaN."""
        return None

    def ask(self, state: GAState) -> np.ndarray:
        """(R, K) population slots to evaluate this generation."""
        raise NotImplementedError

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Record ``fitness`` (R, K) of the asked slots and breed, in place."""
        raise NotImplementedError

    def fitness_changed(self, state: GAState) -> None:
        """Called before :meth:`ask` when the fitness changes from this generation
        on (a new curriculum stage). Methods that keep fitness values beyond one
        generation (an archive) may re-score them; the default does nothing."""

    def summary(self, state: GAState) -> dict:
        """The method's own figures for ``summary.json`` (an archive's coverage); default none."""
        return {}

    def score(self, state: GAState, asked: np.ndarray, evaluation) -> np.ndarray:  # noqa: ANN001
        """What :meth:`tell` selects on, from an ``evaluate.Evaluation``: its fitness.

        Methods that select on more than fitness (novelty) override this.
        """
        return evaluation.fitness
