"""Selection methods behind one ask/tell interface (EvoJAX style).

Each method is one module of this package that decorates its class with
:func:`register`; adding a method means adding one file. Every method works on
R runs in lockstep, each run drawing from its own generator ``state.rng[r]``.

=====================  ==========================================================
``total``              generational: roulette wheel on fitness, elitism (best kept)
``tournament-random``  steady state: four disjoint groups of four drawn uniformly
``tournament-linear``  steady state: groups are runs of a window on a ring
``tournament-2d``      steady state: groups are 2x2 blocks of a 4x4 window on a
                       2-D torus of the population (5 x 4 for 20)
``islands``            ``tournament-2d`` on islands of 20, ring migration
                       every 250 generations (population 40, 60, 80, ...)
``novelty``            ``tournament-2d`` selecting on fitness plus the novelty of
                       the team's behaviour (reward, capture rate)
``map-elites``         quality diversity: a 10 x 10 archive of elites over (capture
                       rate, robots adjacent to the prey), P children of elites a
                       generation (the ``ribs`` library, the ``qd`` extra)
``cmaes``              CMA-ES over the 85 weights of a fixed linear topology
                       (sensor bits and bias -> outputs) written in the genome;
                       all P candidates evaluated every generation
``hybrid``             ``tournament-2d`` until 2000 generations after the first
                       change of fitness (the curriculum's), then CMA-ES over the
                       weight fields of the best evolved genome, its topology
                       fixed; 16 candidates a generation
=====================  ==========================================================

Incremental evolution (a curriculum of games and fitness) is not a selection
method but a schedule of evaluations: ``EvolveConfig.stages``
(``evolution.curriculum``), usable with any of them.
"""

from __future__ import annotations

import importlib
import pkgutil

from evolution.network import NetworkSpec
from evolution.selection.base import GAState, Operators, Selection, register, registry

__all__ = ["FITNESS_MEMORY", "GAState", "Operators", "Selection", "make", "methods",
           "register"]

for _mod in pkgutil.iter_modules(__path__):
    if _mod.name != "base":
        importlib.import_module(f"{__name__}.{_mod.name}")


def methods() -> tuple[str, ...]:
    """Names of all registered selection methods."""
    return tuple(sorted(registry))


#: ``EvolveConfig.fitness_memory`` values (``Selection.fitness_memory``).
FITNESS_MEMORY = ("last", "lifetime")


def make(name: str, population: int, operators: Operators,
         network: NetworkSpec | None = None, fitness_memory: str = "last") -> Selection:
    """The selection method ``name`` for populations of ``population`` genomes of
    ``network``, selecting on each genome's ``fitness_memory`` fitness."""
    if name not in registry:
        raise ValueError(f"method must be one of {methods()}, got {name!r}")
    if fitness_memory not in FITNESS_MEMORY:
        raise ValueError(f"fitness_memory must be one of {FITNESS_MEMORY}, got {fitness_memory!r}")
    cls = registry[name]
    if fitness_memory != "last" and not cls.remembers_fitness:
        able = tuple(m for m, c in sorted(registry.items()) if c.remembers_fitness)
        raise ValueError(f"fitness_memory {fitness_memory!r} needs a method whose slots keep "
                         f"their genome between evaluations, one of {able}; method {name!r} "
                         "takes only 'last'")
    sel = cls(population, operators, network)
    sel.fitness_memory = fitness_memory
    return sel
