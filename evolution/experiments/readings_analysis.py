"""The readings experiment's report: a table per reading of the paper's rules.

Files written into the sweep folder (beside ``runs.npz`` and ``curves.csv``,
which :class:`~evolution.experiments.analysis.Analysis` writes as for the figures):

``heldout.csv``       per run: the final best team's team reward and capture rate
                      on the held-out episodes (``pursuit eval``'s protocol:
                      :data:`~pursuit_env.evaluate.HELD_OUT_SEED`, the team's ties
                      seeded alike)
``readings.md/.csv``  an overview (one row per reading and method), then one
                      table per reading with what the paper's text says
``phases.csv/.png``   behaviour phases of the snapshot teams (unless skipped)
``summary.json``      everything above in one place

Per configuration and method: *reward* is the paper's "reward value" as Table 4
is read for the figures (the generation's mean team reward over the last 5% of
generations, mean over runs, 95% t-interval); *best* is the other reading of
that column, the generation's best fitness (the best evaluated class's team
reward) over the same generations; *held out* is each run's final best team
on the held-out episodes; *phases* are the shares of the final snapshot teams'
replayed episodes in behaviour phases 1 / 2 / 3 (``phases.py``).
"""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np

from evolution.experiments.analysis import (
    FINAL_SHARE,
    PAPER_TABLE4,
    Analysis,
    _write_csv,
    final_reward,
)
from evolution.experiments.chunk import unpack
from evolution.experiments.configs import METHOD_LABEL
from evolution.experiments.readings import READINGS
from evolution.trainer import METRIC_COLUMNS, EvolveConfig
from pursuit_common import stats
from pursuit_common.atomic import atomic_write_text
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

BEST = METRIC_COLUMNS.index("best_fitness")


def _ci(x: np.ndarray, low: float = 0.0, high: float | None = None) -> tuple[float, float, float]:
    m, lo, hi = (float(v) for v in stats.mean_ci(np.asarray(x, np.float64)))
    lo = max(low, lo) if np.isfinite(lo) else m
    hi = (min(high, hi) if high is not None else hi) if np.isfinite(hi) else m
    return m, lo, hi


def _fmt(c: tuple[float, float, float], scale: float = 1.0, digits: int = 1) -> str:
    m, lo, hi = (scale * v for v in c)
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


class ReadingsAnalysis(Analysis):
    """Everything computed from the finished chunks of a readings sweep.

    Args:
        sweep: a :class:`~evolution.experiments.readings.ReadingsSweep` whose chunks are done.
        phase_episodes: episodes replayed per snapshot team for the behaviour phases.
        heldout_episodes: held-out episodes per final team.
    """

    def __init__(self, sweep: Any, phase_episodes: int = 20,
                 heldout_episodes: int = HELD_OUT_EPISODES) -> None:
        super().__init__(sweep, phase_episodes=phase_episodes)
        self.heldout_episodes = int(heldout_episodes)

    def write_heldout(self) -> None:
        """Every run's final best team on the held-out episodes; ``heldout.csv``."""
        from evolution.teams import EvolvedTeam
        from pursuit_env.evaluate import run_episodes

        rows = []
        for name, d in self.data.items():
            cfg = EvolveConfig.from_dict(d["config"])
            env = cfg.env_config()
            teams = unpack(d["best_team"], d["genome_bits"])  # (R, T, L)
            rew, cap = np.zeros(len(teams)), np.zeros(len(teams))
            for r, team in enumerate(teams):
                judge = EvolvedTeam(team, cfg.network, env, seed=HELD_OUT_SEED)
                res = run_episodes(judge, env, self.heldout_episodes, seed=HELD_OUT_SEED)
                rew[r], cap[r] = float(res["team_reward"].mean()), float(res["captured"].mean())
                rows.append({"config": name, "run": int(d["run_index"][r]),
                             "run_seed": int(d["run_seeds"][r]), "episodes": self.heldout_episodes,
                             "team_reward": round(rew[r], 4), "capture_rate": round(cap[r], 4)})
            d["heldout_reward"], d["heldout_capture"] = rew, cap
        _write_csv(self.out / "heldout.csv", rows)

    def rows(self) -> list[dict[str, Any]]:
        """One row per configuration: the numbers of the readings tables."""
        final_phases = self.summary.get("phases", {}).get("final", {})
        out = []
        for name, d in self.data.items():
            s = self.settings[name]
            g = d["metrics"].shape[1]
            k = max(1, int(round(g * FINAL_SHARE)))
            best = d["metrics"][:, g - k:, BEST].astype(np.float64).mean(axis=1)
            paper = PAPER_TABLE4.get(s.method, (None, None, None))[2]
            row: dict[str, Any] = {
                "config": name, "reading": s.reading, "verdict": READINGS[s.reading].verdict,
                "method": s.method, "runs": int(len(d["final"])), "generations": int(g),
                "reward": _ci(final_reward(d["metrics"])), "paper": paper, "best": _ci(best),
                "heldout_reward": _ci(d["heldout_reward"]),
                "heldout_capture": _ci(d["heldout_capture"], 0.0, 1.0),
                "heldout_episodes": self.heldout_episodes,
                "phases": None, "phase2_looping": None}
            if name in final_phases:
                row["phases"] = final_phases[name]["phase_shares"]
                row["phase2_looping"] = final_phases[name]["phase2_looping"]
            out.append(row)
        self._versus_literal(out)
        return out

    def _versus_literal(self, rows: list[dict[str, Any]]) -> None:
        """Each reading's final rewards against the literal GA's of the same method:
        the mean difference and a two-sided Mann-Whitney U test, Holm-corrected over
        every comparison of the sweep (``vs_literal``, ``p_holm``)."""
        literal = {r["method"]: self.data[r["config"]]["final"] for r in rows
                   if r["reading"] == "literal"}
        tested, ps = [], []
        for r in rows:
            r["vs_literal"], r["p"], r["p_holm"] = None, None, None
            lit, mine = literal.get(r["method"]), self.data[r["config"]]["final"]
            if r["reading"] == "literal" or lit is None:
                continue
            r["vs_literal"] = float(mine.mean() - lit.mean())
            if len(lit) >= 2 and len(mine) >= 2:
                r["p"] = stats.mann_whitney(mine, lit)[1]
                tested.append(r)
                ps.append(r["p"])
        for r, p in zip(tested, stats.holm(ps)):
            r["p_holm"] = p

    def readings_md(self, rows: list[dict[str, Any]]) -> str:
        """The Markdown report: the overview, then a section per reading."""
        sp = self.sweep.spec
        md = io.StringIO()
        md.write(f"### Readings of the rules: the literal GA at cp 0.6 / mp 0.03 "
                 f"({sp.runs} runs x {sp.generations} generations per cell)\n\n")
        md.write(f"reward: the generation's mean team reward over the last {FINAL_SHARE:.0%} "
                 f"of generations, mean over runs [95% CI]; capture: the final best teams' "
                 f"share of held-out episodes with a capture ({self.heldout_episodes} "
                 f"episodes, seed {HELD_OUT_SEED}), mean over runs [95% CI]; paper: Table 4 "
                 f"(cp=0.6, mp=0.03).\n\n")
        md.write("vs literal: the difference of mean final reward from the literal GA's "
                 "(same method), with a two-sided Mann-Whitney U test on the runs' final "
                 "rewards, Holm-corrected over all the rows. text: what the paper's text "
                 "says of the reading (for, open, against).\n\n")
        md.write("| reading | text | method | reward [95% CI] | paper | vs literal (p Holm) "
                 "| capture % [95% CI] | phase 3 % |\n|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            p3 = "-" if r["phases"] is None else f"{100 * r['phases'][2]:.0f}"
            vs = "-" if r["vs_literal"] is None else f"{r['vs_literal']:+.1f}" + (
                "" if r["p_holm"] is None else f" ({r['p_holm']:.2g})")
            md.write(f"| {r['reading']} | {r['verdict']} | {METHOD_LABEL[r['method']]} | "
                     f"{_fmt(r['reward'])} | {'-' if r['paper'] is None else r['paper']} | "
                     f"{vs} | {_fmt(r['heldout_capture'], 100)} | {p3} |\n")
        by_reading: dict[str, list[dict[str, Any]]] = {}
        for r in rows:
            by_reading.setdefault(r["reading"], []).append(r)
        for reading, rs in by_reading.items():
            info = READINGS[reading]
            md.write(f"\n## {reading}\n\n{info.description}. Options: "
                     f"`{json.dumps(info.overrides, sort_keys=True) if info.overrides else 'none'}`."
                     f"\n\nThe paper ({info.verdict}): {info.paper}.\n\n")
            md.write("| method | reward [95% CI] | paper | best fitness [95% CI] | "
                     "held-out reward [95% CI] | held-out capture % [95% CI] | "
                     "phases 1 / 2 / 3 % | phase 2 looping % |\n"
                     "|---|---|---|---|---|---|---|---|\n")
            for r in rs:
                ph = "-" if r["phases"] is None else " / ".join(
                    f"{100 * v:.0f}" for v in r["phases"])
                loop = "-" if r["phase2_looping"] is None else f"{100 * r['phase2_looping']:.0f}"
                md.write(f"| {METHOD_LABEL[r['method']]} | {_fmt(r['reward'])} | "
                         f"{'-' if r['paper'] is None else r['paper']} | {_fmt(r['best'])} | "
                         f"{_fmt(r['heldout_reward'])} | {_fmt(r['heldout_capture'], 100)} | "
                         f"{ph} | {loop} |\n")
        return md.getvalue()

    def write_readings(self) -> str:
        """``readings.md`` and ``readings.csv``; returns the Markdown."""
        rows = self.rows()
        md = self.readings_md(rows)
        atomic_write_text(self.out / "readings.md", md)
        flat = []
        for r in rows:
            f = {k: v for k, v in r.items() if not isinstance(v, tuple | list)}
            for k in ("reward", "best", "heldout_reward", "heldout_capture"):
                f[f"{k}_mean"], f[f"{k}_lo"], f[f"{k}_hi"] = (round(v, 4) for v in r[k])
            for i in range(3):
                f[f"phase{i + 1}_share"] = None if r["phases"] is None else r["phases"][i]
            flat.append(f)
        _write_csv(self.out / "readings.csv", flat)
        self.summary["readings"] = rows
        return md

    def write_all(self, timing: dict[str, Any] | None = None, phases: bool = True,
                  robustness: bool = False) -> dict[str, Any]:
        """Every output of the readings experiment; returns the summary (``summary.json``)."""
        self.write_curves()
        self.write_heldout()
        if phases:
            self.write_phases()
        self.write_readings()
        self.summary["sweep"] = self.sweep.spec.to_dict()
        self.summary["readings_defined"] = {n: {"description": r.description,
                                                "overrides": r.overrides, "paper": r.paper,
                                                "verdict": r.verdict}
                                            for n, r in READINGS.items()}
        self.summary["chunk_compute_s"] = sum(d["wall_s"] for d in self.data.values())
        return self.write_summary(timing)
