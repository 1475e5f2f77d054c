"""The paper's experiment grid: twelve GA configurations behind Figs. 9-11 and Table 4.

========  ===========================================================  =====
figure    configurations                                               count
========  ===========================================================  =====
Fig. 9    mp 0 / 0.03 / 0.07 at cp 0.6; 2-D area, random, linear       9
Fig. 10   cp 0.3 / 0.6 / 0.8 at mp 0.03; 2-D area                      3
Fig. 11   the four competition methods at cp 0.6, mp 0.03              4
Table 4   Fig. 9's nine and Fig. 10's three                            11
========  ===========================================================  =====

``table4-mean`` reruns Table 4's eleven configurations with every fitness the
mean of :data:`MEAN_EPISODES` episodes (common random numbers) instead of one:
does less evaluation noise alone lift them toward the paper's 45-52?

A configuration used by two figures (e.g. 2-D area at cp 0.6 / mp 0.03 is in
all three) is one entry and is run once. Each configuration is the trainer's
default :class:`~evolution.trainer.EvolveConfig` (or a user's base) with only
the method, crossover rate and mutation rate replaced: the network and every
other setting stay whatever the project's defaults are.

Run ``i`` of configuration ``c`` is seeded by :func:`run_seed` from
``(sweep seed, c, i)`` through a stable hash, so every run is independent, has
the same seed in every sweep that contains it, and gives the same numbers on
any executor.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass

from evolution.trainer import EvolveConfig

# Short names used in file names and legends, and the paper's labels.
METHOD_SHORT = {"tournament-2d": "2d", "tournament-linear": "linear",
                "tournament-random": "random", "total": "total"}
METHOD_LABEL = {"tournament-2d": "2-D area (2D-AVR)", "tournament-linear": "linear area (LNR-AVR)",
                "tournament-random": "random (TOR-AVR)", "total": "total competition"}
TOURNAMENTS = ("tournament-2d", "tournament-linear", "tournament-random")
FIG9_MP = (0.0, 0.03, 0.07)
FIG10_CP = (0.3, 0.6, 0.8)
BASE_CP, BASE_MP = 0.6, 0.03


@dataclass(frozen=True, order=True)
class Setting:
    """One cell of the grid: a selection method and its operator rates."""

    method: str
    cp: float
    mp: float

    @property
    def name(self) -> str:
        """Stable file-safe name, e.g. ``2d_cp0.6_mp0.03``."""
        return f"{METHOD_SHORT[self.method]}_cp{self.cp:g}_mp{self.mp:g}"

    def evolve_config(self, base: EvolveConfig, generations: int) -> EvolveConfig:
        """``base`` with this method, these rates and ``generations``; all else kept."""
        ops = dataclasses.replace(base.operators, crossover_rate=float(self.cp),
                                  mutation_rate=float(self.mp))
        return dataclasses.replace(base, method=self.method, operators=ops,
                                   generations=int(generations))


def _fig9() -> list[Setting]:
    return [Setting(m, BASE_CP, mp) for mp in FIG9_MP for m in TOURNAMENTS]


def _fig10() -> list[Setting]:
    return [Setting("tournament-2d", cp, BASE_MP) for cp in FIG10_CP]


def _fig11() -> list[Setting]:
    return [Setting(m, BASE_CP, BASE_MP) for m in (*TOURNAMENTS, "total")]


def _unique(settings: list[Setting]) -> list[Setting]:
    seen: dict[str, Setting] = {}
    for s in settings:
        seen.setdefault(s.name, s)
    return list(seen.values())


EXPERIMENTS = {
    "fig9": _fig9(),
    "fig10": _fig10(),
    "fig11": _fig11(),
    "table4": _unique(_fig9() + _fig10()),
    "table4-mean": _unique(_fig9() + _fig10()),
    "all": _unique(_fig9() + _fig10() + _fig11()),
}


MEAN_EPISODES = 10
# EvolveConfig fields an experiment sets on top of the sweep's base.
EXPERIMENT_BASE: dict[str, dict] = {"table4-mean": {"episodes_per_generation": MEAN_EPISODES}}


def settings_for(experiment: str, only: list[str] | None = None) -> list[Setting]:
    """The configurations of ``experiment``, optionally filtered to names in ``only``."""
    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment must be one of {tuple(EXPERIMENTS)}, got {experiment!r}")
    out = EXPERIMENTS[experiment]
    if only:
        names = {s.name for s in out}
        bad = sorted(set(only) - names)
        if bad:
            raise ValueError(f"unknown configuration(s) {bad} for {experiment}; "
                             f"choose from {sorted(names)}")
        out = [s for s in out if s.name in set(only)]
    return list(out)


def run_seed(sweep_seed: int, config_name: str, run: int) -> int:
    """Seed of run ``run`` of ``config_name``: a 63-bit BLAKE2b hash, stable across
    Python versions and processes (unlike ``hash()``)."""
    msg = f"pursuit-sweep/v1/{int(sweep_seed)}/{config_name}/{int(run)}".encode()
    return int.from_bytes(hashlib.blake2b(msg, digest_size=8).digest(), "little") >> 1
