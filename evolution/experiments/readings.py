"""``pursuit experiment readings``: the paper's literal GA under each reading of its open rules.

The paper's literal GA (``pursuit evolve --paper``: crossover 0.6, mutation 0.03
per bit, lowest-index ties, ignore mapping, no bias, one episode per evaluation,
no curriculum) scores about 33 on Table 4's cp 0.6 / mp 0.03 configurations
where the paper reports 45-52. The paper leaves many rules open. Each entry of
:data:`READINGS` is one alternative reading: a set of ``EvolveConfig`` fields
(``env`` for the game, ``network``, ``operators``, ``evaluation``, ...) laid over
the literal base (:data:`LITERAL_BASE`), with what the paper's text says for or
against it. Single readings change one option; combinations
(:data:`COMBINATIONS`) join the promising ones.

A configuration of this experiment is a pair (reading, Table 4 setting), named
``<reading>__<setting>``, e.g. ``ties-random__2d_cp0.6_mp0.03``; its runs are
seeded like every sweep's (``configs.run_seed`` of that name), and it is run,
checkpointed and resumed by the same sweep machinery as the figures.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

from evolution.experiments.chunk import ChunkTask
from evolution.experiments.configs import BASE_CP, BASE_MP, METHOD_SHORT, TOURNAMENTS, Setting
from evolution.experiments.sweep import Sweep
from evolution.trainer import EvolveConfig


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's open rules.

    Attributes:
        description: what changes, in words.
        overrides: ``EvolveConfig`` fields laid over the literal base; nested
            ``env`` / ``network`` / ``operators`` dicts are merged key by key.
        paper: what the paper's text says for or against this reading.
        verdict: ``"literal"`` (our reading), ``"for"`` (the text supports it),
            ``"open"`` (the text says nothing either way) or ``"against"`` (the
            text says otherwise).
    """

    description: str
    overrides: dict[str, Any]
    paper: str
    verdict: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")


VERDICTS = ("literal", "for", "open", "against")

#: The literal GA (``pursuit evolve --paper``) as ``EvolveConfig`` fields over the
#: project's defaults; every reading starts from it. The crossover and mutation
#: rates are each Table 4 setting's own.
LITERAL_BASE: dict[str, Any] = {
    "operators": {"crossover_rate": BASE_CP, "mutation_rate": BASE_MP, "mutation_unit": "bit"},
    "network": {"mapping": "ignore", "ties": "lowest", "bias": False},
    "episodes_per_generation": 1, "stages": [], "restarts": 1,
}

#: The single readings: one option changed from the literal GA.
SINGLE: dict[str, Reading] = {
    "literal": Reading(
        "our reading: pursuit evolve --paper", {},
        "crossover 0.6 and mutation 0.03 (Table 3), a prey that flees with the priority "
        "left > right > up > down (Sec. 4.1), 20-step episodes that go on after a capture, "
        "sensors of range 2 for robot and prey (Fig. 4), 32 inputs (16 bits and their copy), "
        "21 hidden, 5 outputs (Fig. 5)", "literal"),
    # -- the game -----------------------------------------------------------------
    "prey-random-ties": Reading(
        "the prey breaks ties between equally good cells at random",
        {"env": {"prey_policy": "random_ties"}},
        "'the prey is given a primitive priority in moving directions as left, "
        "right, up, and down with decreasing order of priority' (Sec. 4.1)", "against"),
    "prey-sees-1": Reading(
        "the prey sees predators 1 cell away only",
        {"env": {"prey_sensor_range": 1}},
        "'both robot and prey can identify distance by 2 spaces' (Fig. 4); "
        "Table 3's escape strategy ('when moving to up-and-down or right-and-left by 1') "
        "can be read as judging only the adjacent cells", "against"),
    "move-order-index": Reading(
        "predators move in index order (robot 0 first) instead of a fresh random order",
        {"env": {"move_order": "index"}},
        "the order of moves within a step is never stated; 'there will not occur any "
        "collision among them' (Sec. 4.1) only says that cells hold one agent", "open"),
    "sensors16": Reading(
        "16 inputs (the sensor bits without their copy)",
        {"env": {"observation": "sensors16"}},
        "'32 nodes are used: 8 nodes for prey identification, 8 nodes for robot "
        "identification, and 16 nodes that are exactly duplicated' (Sec. 3.1)", "against"),
    "life-22": Reading(
        "22-step episodes",
        {"env": {"max_cycles": 22}},
        "against by Table 3 ('Activity time: 20') and Sec. 4.1 ('life time (20 movements)'); "
        "for by Fig. 12, whose episode runs from time 10 to time 22", "against"),
    # -- the network ----------------------------------------------------------------
    "ties-random": Reading(
        "tied outputs are broken at random (a blind network wanders instead of EATing)",
        {"network": {"ties": "random"}},
        "robots take 'the action corresponding to the maximum output value' "
        "(Sec. 3.3); ties are not mentioned", "open"),
    "mapping-modulo": Reading(
        "out-of-range from/to fields wrap onto valid nodes instead of being inactive",
        {"network": {"mapping": "modulo"}},
        "7-bit fields 'can express 128 nodes' (Sec. 3.3) for a 58-node network; what "
        "a field past the last node means is not said", "open"),
    "bias": Reading(
        "a constant-1 bias input (node 58)",
        {"network": {"bias": True}},
        "the network has 32 input, 21 hidden and 5 output units (Fig. 5) and no "
        "bias is named", "against"),
    "identity": Reading(
        "linear hidden nodes (identity activation)",
        {"network": {"activation": "identity"}},
        "Sec. 2.3 sums the weighted inputs, g(x) = sum x_i w_i, and gives the output "
        "as y = g(x) with g 'the activation function', i.e. the sum itself", "for"),
    "step": Reading(
        "threshold hidden nodes (step activation)",
        {"network": {"activation": "step"}},
        "the activation function is not named beyond Sec. 2.3's y = g(x)", "open"),
    "weight-scale-1": Reading(
        "a weight field of magnitude m is the weight m (scale 1 instead of 1/8)",
        {"network": {"weight_scale": 1.0}},
        "the example descriptor's weight field '100001 (indicate connection weight "
        "-1)' (Sec. 3.3) has magnitude 1 and weight -1", "for"),
    "descriptors-50": Reading(
        "50 connection descriptors per genome (1,000 bits)",
        {"network": {"n_descriptors": 50}},
        "the genome's length is not given ('n/m number of connections', Sec. 3.3)",
        "open"),
    "descriptors-200": Reading(
        "200 connection descriptors per genome (4,000 bits)",
        {"network": {"n_descriptors": 200}},
        "the genome's length is not given ('n/m number of connections', Sec. 3.3)",
        "open"),
    # -- the evolution --------------------------------------------------------------
    "mutation-per-descriptor": Reading(
        "mutation 0.03 per descriptor (one of its bits flips) instead of per bit",
        {"operators": {"mutation_unit": "descriptor"}},
        "'the rate that the least unit of genetic information can be mutated' "
        "(Table 3): a bit, or a connection descriptor", "open"),
    "team-evaluation": Reading(
        "one shared episode per evaluation in which robot i runs genome i and earns its "
        "own fitness F^i",
        {"evaluation": "team"},
        "F^i is 'the ith robot's' fitness (Sec. 3.4), and 'the fitness values of the "
        "corresponding class are cumulated based on each robot's fitness values' "
        "(Sec. 4.1, Step 4) can mean one robot per class or a class's 20 copies", "open"),
    "different-episodes": Reading(
        "each genome meets its own episode (no common random numbers)",
        {"same_episodes": False},
        "Step 2 'initialize environments' for every class, without saying whether "
        "they share the placement", "open"),
}

#: Combinations, chosen from the single readings at a reduced scale (2-D area, 3 runs x
#: 4,000 generations; ``docs/experiments.md``): of the single readings only
#: ``prey-sees-1`` lifts the reward far above the literal GA's; ``life-22``,
#: ``move-order-index``, ``weight-scale-1`` and ``bias`` were at or slightly above it
#: and every other one at or below. So ``prey-sees-1`` is combined with each of the
#: others that did not lower the reward, and with all of them; and the two readings
#: the text supports (``identity``, ``weight-scale-1``) are run together.
COMBINATIONS: dict[str, tuple[str, ...]] = {
    "text-for": ("identity", "weight-scale-1"),
    "prey-sees-1+life-22": ("prey-sees-1", "life-22"),
    "prey-sees-1+move-order-index": ("prey-sees-1", "move-order-index"),
    "prey-sees-1+weight-scale-1": ("prey-sees-1", "weight-scale-1"),
    "prey-sees-1+bias": ("prey-sees-1", "bias"),
    "prey-sees-1+all-promising": ("prey-sees-1", "move-order-index", "weight-scale-1", "bias"),
}


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it; dicts are merged key by key (a copy)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _combine(parts: tuple[str, ...]) -> Reading:
    over: dict[str, Any] = {}
    for p in parts:
        over = merge(over, SINGLE[p].overrides)
    worst = max((SINGLE[p].verdict for p in parts), key=VERDICTS.index)
    return Reading(" + ".join(SINGLE[p].description for p in parts), over,
                   "; ".join(f"{p}: {SINGLE[p].verdict}" for p in parts), worst)


#: Every reading by name: the single ones, then the combinations.
READINGS: dict[str, Reading] = {**SINGLE, **{n: _combine(p) for n, p in COMBINATIONS.items()}}

#: Table 4's cp 0.6 / mp 0.03 configurations, by the short names ``--methods`` takes.
METHODS = {METHOD_SHORT[m]: m for m in (*TOURNAMENTS, "total")}
DEFAULT_METHODS = tuple(METHOD_SHORT[m] for m in TOURNAMENTS)


@dataclass(frozen=True, order=True)
class ReadingSetting(Setting):
    """A Table 4 setting played under one reading of the rules."""

    reading: str = "literal"

    def __post_init__(self) -> None:
        if self.reading not in READINGS:
            raise ValueError(f"unknown reading {self.reading!r}; choose from {sorted(READINGS)}")

    @property
    def setting_name(self) -> str:
        """The Table 4 setting's own name, e.g. ``2d_cp0.6_mp0.03``."""
        return Setting(self.method, self.cp, self.mp).name

    @property
    def name(self) -> str:
        """``<reading>__<setting>``, e.g. ``ties-random__2d_cp0.6_mp0.03``."""
        return f"{self.reading}__{self.setting_name}"

    def evolve_config(self, base: EvolveConfig, generations: int) -> EvolveConfig:
        """``base`` under this reading, with this method, these rates and ``generations``."""
        read = EvolveConfig.from_dict(merge(base.to_dict(), READINGS[self.reading].overrides))
        return Setting.evolve_config(self, read, generations)


def _names(text: str | None, allowed: Any, what: str) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError(f"--{what} is empty; choose from {', '.join(allowed)}")
    bad = [n for n in names if n not in allowed]
    if bad:
        raise ValueError(f"unknown {what} {', '.join(bad)}; choose from {', '.join(allowed)}")
    return list(dict.fromkeys(names))


def reading_settings(readings: str | None = None, methods: str | None = None,
                     only: list[str] | None = None) -> list[ReadingSetting]:
    """The configurations: every reading (or those named, comma-separated) x every
    method (default the three tournaments; ``total`` may be added) at cp 0.6 / mp 0.03;
    ``only``: keep just these configuration names."""
    rs = _names(readings, tuple(READINGS), "readings") or list(READINGS)
    ms = _names(methods, tuple(METHODS), "methods") or list(DEFAULT_METHODS)
    out = [ReadingSetting(METHODS[m], BASE_CP, BASE_MP, r) for r in rs for m in ms]
    if only:
        names = [s.name for s in out]
        bad = [n for n in only if n not in names]
        if bad:
            raise ValueError(f"unknown configuration(s) {bad} for readings; choose from "
                             f"<reading>__<setting> names such as {names[0]}")
        out = [s for s in out if s.name in set(only)]
    return out


def describe() -> str:
    """Every reading, its changes and what the paper says (``--list``)."""
    lines = []
    for name, r in READINGS.items():
        over = ", ".join(f"{k}.{kk}={vv}" if isinstance(v, dict) else f"{k}={v}"
                         for k, v in r.overrides.items()
                         for kk, vv in (v.items() if isinstance(v, dict) else [(None, v)]))
        lines.append(f"{name} [{r.verdict}]: {r.description}"
                     f"{' (' + over + ')' if over else ''}\n    paper: {r.paper}")
    return "\n".join(lines)


class ReadingsSweep(Sweep):
    """The readings' sweep: a finished chunk counts as done only if it also holds this
    configuration (a reading whose options changed in :data:`READINGS` is rerun, not
    silently kept: the sweep's identity records the base, not each reading) and every
    array the analysis reads (a chunk without ``best_team`` is redone, not a crash later)."""

    def is_done(self, task: ChunkTask) -> bool:  # noqa: D102
        if not super().is_done(task):
            return False
        import json

        import numpy as np

        from evolution.experiments.sweep import CHUNK_ARRAYS

        try:
            with np.load(self.chunk_path(task), allow_pickle=False) as z:
                if any(k not in z.files for k in (*CHUNK_ARRAYS, "genome_bits")):
                    return False
                stored = EvolveConfig.from_dict(json.loads(str(z["config"]))).to_dict()
        except (ValueError, TypeError, KeyError):
            return False
        return stored == EvolveConfig.from_dict(task.config).to_dict()
