"""What a MARL algorithm file declares (see :mod:`baselines.marl_algorithms`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Setting:
    """One algorithm-specific setting (``--set NAME=VALUE``), with its default and range.

    Attributes:
        default: the value when the run does not set it.
        low, high: the allowed range (inclusive).
        integer: whether the value must be an integer (else any finite number).
        help: what it does.
    """

    default: float | int
    low: float
    high: float
    integer: bool = False
    help: str = ""

    def check(self, name: str, value: Any) -> float | int:
        """``value`` if it fits, else a ValueError naming ``name`` and the range."""
        kind = int if self.integer else int | float
        if (isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value)
                or not self.low <= value <= self.high):
            what = "an integer" if self.integer else "a number"
            raise ValueError(f"{name} must be {what} in [{self.low:g}, {self.high:g}], got {value!r}")
        return value


@dataclass(frozen=True)
class MarlAlgorithm:
    """One BenchMARL algorithm as the trainer runs it.

    Attributes:
        name: the CLI name (``pursuit baseline train NAME``); the file's name.
        title: a one-line description (help texts, docs).
        benchmarl_config: the name of its config class in ``benchmarl.algorithms``
            (imported only when a run starts).
        on_policy: PPO-style (``epochs``, ``minibatch_frames``, ``lmbda``,
            ``clip_epsilon``, ``entropy_coef`` apply) or replay-based (``buffer_frames``,
            ``batch_frames``, ``updates_per_iteration``, ``eps_start``, ``eps_end``).
        act: how its saved team acts by default: ``"sample"`` or ``"argmax"``.
        agent_steps: its default training budget (agent-steps).
        settings: its own settings (``MarlConfig.options``) and their defaults.
        configure: ``configure(algo_config, cfg, options)`` puts the run's settings into
            BenchMARL's config object (``options``: :attr:`settings` with the run's values).
        order: position in the CLI's list.
    """

    name: str
    title: str
    benchmarl_config: str
    on_policy: bool
    act: str
    agent_steps: int
    settings: dict[str, Setting] = field(default_factory=dict)
    configure: Callable[[Any, Any, dict[str, Any]], None] | None = None
    order: int = 100

    def options(self, given: dict[str, Any]) -> dict[str, Any]:
        """The algorithm's settings: defaults with ``given`` applied, each checked."""
        unknown = sorted(set(given) - set(self.settings))
        if unknown:
            raise ValueError(f"options: unknown key(s) {unknown} for {self.name}; allowed: "
                             f"{sorted(self.settings)}")
        return {k: s.check(k, given.get(k, s.default)) for k, s in self.settings.items()}

    def algorithm_config(self, cfg: Any) -> Any:
        """BenchMARL's config object for the run ``cfg`` (a ``MarlConfig``); imports BenchMARL."""
        import benchmarl.algorithms as algorithms

        ac = getattr(algorithms, self.benchmarl_config).get_from_yaml()
        if self.configure is not None:
            self.configure(ac, cfg, self.options(cfg.options))
        return ac


__all__ = ["MarlAlgorithm", "Setting"]
