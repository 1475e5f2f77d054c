"""The MARL algorithm registry: one file per BenchMARL algorithm.

Every module of this package (except those starting with ``_``) declares one
:class:`~baselines.marl_algorithms._base.MarlAlgorithm` named ``ALGORITHM``: its
name on the command line, its BenchMARL config class, its defaults (budget, how
the saved team acts) and its own settings. :data:`REGISTRY` collects them when
the package is imported; nothing here imports torch or BenchMARL, so ``pursuit
eval`` can name the algorithms of a saved model without the ``marl`` extra.

Adding an algorithm is one new file here (see docs/architecture.md, "Adding a
MARL algorithm"); the trainer, ``pursuit baseline train`` and the model files
read the registry.
"""

from __future__ import annotations

import importlib
import pkgutil

from baselines.marl_algorithms._base import MarlAlgorithm, Setting

#: Every algorithm by name, in the order the CLI lists them.
REGISTRY: dict[str, MarlAlgorithm] = {}


def _discover() -> None:
    found = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        algo = getattr(module, "ALGORITHM", None)
        if not isinstance(algo, MarlAlgorithm):
            raise TypeError(f"{module.__name__} must declare ALGORITHM = MarlAlgorithm(...)")
        if algo.name != info.name:
            raise TypeError(f"{module.__name__} declares {algo.name!r}; the file names the algorithm")
        found.append(algo)
    for algo in sorted(found, key=lambda a: (a.order, a.name)):
        REGISTRY[algo.name] = algo


_discover()

#: The algorithms' names (``pursuit baseline train`` choices, the sidecar's ``algo``).
ALGOS: tuple[str, ...] = tuple(REGISTRY)


def get(name: str) -> MarlAlgorithm:
    """The algorithm called ``name``; a ValueError naming the allowed ones otherwise."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise ValueError(f"algo must be one of {ALGOS}, got {name!r}")
    return REGISTRY[name]


__all__ = ["ALGOS", "REGISTRY", "MarlAlgorithm", "Setting", "get"]
