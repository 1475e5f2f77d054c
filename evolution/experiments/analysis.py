"""Turn a finished sweep into the paper's figures and tables, and more.

Files written into the sweep folder (all small enough to commit):

``runs.npz``          per run: block-mean metrics (runs, blocks, 6) float32,
                      seeds, final reward, best team's held-out fitness
``curves.csv``        per configuration and block of generations: mean and 95%
                      CI (over runs) of team reward, capture rate, captured
                      steps and capture events
``fig9.png`` ...      the paper's Figs. 9-11: reward against generation, one
                      line per method or rate, smoothed, 95% CI bands
``table4.md/.csv``    Table 4 beside the paper's numbers, plus rank tests
``phases.csv/.png``   behaviour phase shares of replayed snapshot teams
``robustness.csv/.png``  captures of the final teams with k robots frozen
``summary.json``      the numbers above in one place, wall times, throughput

Table 4's columns are read as follows (the paper does not say; see
``docs/experiments.md``): the reward of a configuration is the team reward
averaged over the last 5% of generations and over runs;
column "(cp=0.6)" is the mean over Fig. 9's mutation rates 0 / 0.03 / 0.07 at
cp 0.6; column "(mp=0.03)" the mean over Fig. 10's crossover rates
0.3 / 0.6 / 0.8 at mp 0.03, which exist only for 2-D area selection (n/a for
the other methods: the twelve configurations do not include them); column
"(cp=0.6 mp=0.03)" the single configuration cp 0.6 / mp 0.03.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from evolution.experiments.configs import (
    BASE_CP,
    BASE_MP,
    FIG9_MP,
    FIG10_CP,
    METHOD_LABEL,
    METHOD_SHORT,
    TOURNAMENTS,
    Setting,
)
from evolution.experiments.replay_reports import ReplayReports, _save, _write_csv
from evolution.trainer import METRIC_COLUMNS, EvolveConfig
from pursuit_common import stats
from pursuit_common.atomic import atomic_savez, atomic_write_text

FINAL_SHARE = 0.05
N_BLOCKS = 200
PAPER_TABLE4 = {  # method: (cp=0.6, mp=0.03, cp=0.6 mp=0.03)
    "tournament-2d": (37, 48, 48),
    "tournament-linear": (48, 53, 52),
    "tournament-random": (52, 46, 45),
}
COLUMNS = ("reward (cp=0.6)", "reward (mp=0.03)", "reward (cp=0.6, mp=0.03)")
COLORS = {"tournament-2d": "tab:blue", "tournament-linear": "tab:green",
          "tournament-random": "tab:orange", "total": "tab:red"}
TR, CAP = METRIC_COLUMNS.index("team_reward"), METRIC_COLUMNS.index("capture_rate")


def final_reward(metrics: np.ndarray, share: float = FINAL_SHARE) -> np.ndarray:
    """Per-run reward at the end: mean team reward over the last ``share`` of generations."""
    g = metrics.shape[1]
    k = max(1, int(round(g * share)))
    return metrics[:, g - k:, TR].astype(np.float64).mean(axis=1)


def block_means(metrics: np.ndarray, n_blocks: int = N_BLOCKS) -> tuple[np.ndarray, np.ndarray]:
    """Per-run means over ``n_blocks`` blocks of generations: ((R, B, C), starts (B + 1,))."""
    g = metrics.shape[1]
    edges = np.unique(np.linspace(0, g, min(n_blocks, g) + 1).round().astype(np.int64))
    out = np.stack([metrics[:, a:b].astype(np.float64).mean(axis=1)
                    for a, b in zip(edges[:-1], edges[1:])], axis=1)
    return out, edges


def agent_steps_per_generation(cfg: EvolveConfig) -> int:
    """Robot-steps simulated by one generation of one run (for throughput figures)."""
    env = cfg.env_config()
    return cfg.episodes_per_generation_played() * env.max_cycles * env.n_predators


# -- the analysis ---------------------------------------------------------------------


class Analysis(ReplayReports):
    """Everything computed from the finished chunks of a sweep.

    Args:
        sweep: a :class:`evolution.experiments.sweep.Sweep` whose chunks are done.
        phase_episodes: episodes replayed per snapshot team for the behaviour phases.
        robust_episodes: episodes per k for the robustness measurement.
        robust_ks: numbers of frozen robots.
    """

    def __init__(self, sweep: Any, phase_episodes: int = 20, robust_episodes: int = 100,
                 robust_ks: tuple[int, ...] = (0, 1, 2, 3, 4, 5)) -> None:
        self.sweep = sweep
        self.out = Path(sweep.out)
        self.phase_episodes, self.robust_episodes = phase_episodes, robust_episodes
        self.robust_ks = tuple(robust_ks)
        self.data = {s.name: sweep.load(s) for s in sweep.settings}
        self.settings = {s.name: s for s in sweep.settings}
        self.summary: dict[str, Any] = {"configurations": {}}

    # -- per-configuration curves -------------------------------------------------
    def write_curves(self) -> None:
        """``runs.npz`` and ``curves.csv``."""
        arrays: dict[str, np.ndarray] = {}
        rows = []
        for name, d in self.data.items():
            s = self.settings[name]
            blocks, edges = block_means(d["metrics"])
            d["blocks"], d["edges"] = blocks, edges
            d["final"] = final_reward(d["metrics"])
            arrays[f"{name}/blocks"] = blocks.astype(np.float32)
            arrays[f"{name}/block_edges"] = edges.astype(np.int64)
            arrays[f"{name}/run_seeds"] = d["run_seeds"]
            arrays[f"{name}/final_reward"] = d["final"]
            arrays[f"{name}/best_fitness"] = d["best_fitness"]
            stat = {c: stats.mean_ci(blocks[:, :, i]) for i, c in enumerate(METRIC_COLUMNS)}
            for b in range(blocks.shape[1]):
                row = {"config": name, "method": s.method, "cp": s.cp, "mp": s.mp,
                       "gen_start": int(edges[b]), "gen_end": int(edges[b + 1]),
                       "runs": blocks.shape[0]}
                for c in ("team_reward", "capture_rate", "captured_steps", "capture_events"):
                    m, lo, hi = stat[c]
                    row[f"{c}_mean"], row[f"{c}_lo"], row[f"{c}_hi"] = (
                        round(float(m[b]), 4), round(float(lo[b]), 4), round(float(hi[b]), 4))
                rows.append(row)
            m, lo, hi = stats.mean_ci(d["final"])
            lo = max(0.0, float(lo))  # a reward is never negative
            fin_cap = d["metrics"][:, -max(1, int(round(d["metrics"].shape[1] * FINAL_SHARE))):,
                                   CAP].astype(np.float64).mean(axis=1)
            cm, clo, chi = np.clip(stats.mean_ci(fin_cap), 0.0, 1.0)
            self.summary["configurations"][name] = {
                "method": s.method, "cp": s.cp, "mp": s.mp, "runs": int(len(d["final"])),
                "final_reward": [float(m), float(lo), float(hi)],
                "final_capture_rate": [float(cm), float(clo), float(chi)],
                "best_team_heldout_fitness_mean": float(np.mean(d["best_fitness"])),
                "chunk_compute_s": d["wall_s"],
            }
        atomic_savez(self.out / "runs.npz", columns=np.array(METRIC_COLUMNS), **arrays)
        _write_csv(self.out / "curves.csv", rows)

    # -- figures ------------------------------------------------------------------
    def _curve_axes(self, ax_r: Any, ax_c: Any, names: list[str], label: Any) -> None:
        for name in names:
            d, s = self.data[name], self.settings[name]
            x = 0.5 * (d["edges"][:-1] + d["edges"][1:])
            color = COLORS.get(s.method) if label(s) == METHOD_LABEL.get(s.method) else None
            for ax, col in ((ax_r, TR), (ax_c, CAP)):
                m, lo, hi = (smooth(v) for v in stats.mean_ci(d["blocks"][:, :, col]))
                lo = np.maximum(lo, 0.0)  # every metric is non-negative
                if col == CAP:
                    m, lo, hi = 100 * m, 100 * lo, np.minimum(100 * hi, 100.0)
                line, = ax.plot(x, m, label=label(s), color=color, lw=1.4)
                ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        ax_r.set_ylabel("team reward")
        ax_c.set_ylabel("capture rate (%)")
        ax_c.set_xlabel("generation")
        ax_r.legend(fontsize=8)
        for ax in (ax_r, ax_c):
            ax.grid(alpha=0.3)

    def write_figures(self) -> list[str]:
        """Figs. 9, 10, 11 for whichever of their configurations the sweep holds."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        written = []
        scale = self._scale_note()
        fig9 = [[n for n in self.data if self.settings[n].cp == BASE_CP
                 and self.settings[n].mp == mp and self.settings[n].method in TOURNAMENTS]
                for mp in FIG9_MP]
        if any(fig9):
            cols = [(mp, names) for mp, names in zip(FIG9_MP, fig9) if names]
            fig, axes = plt.subplots(2, len(cols), figsize=(4.6 * len(cols), 6.5), squeeze=False,
                                     sharex=True, sharey="row")
            for j, (mp, names) in enumerate(cols):
                self._curve_axes(axes[0, j], axes[1, j], names, lambda s: METHOD_LABEL[s.method])
                axes[0, j].set_title(f"mutation rate {mp:g}, crossover rate {BASE_CP:g}")
            fig.suptitle(f"Fig. 9: simulation results of mutation rate ({scale})")
            written.append(_save(fig, self.out / "fig9.png"))
        fig10 = [n for n in self.data if self.settings[n].method == "tournament-2d"
                 and self.settings[n].mp == BASE_MP and self.settings[n].cp in FIG10_CP]
        if len(fig10) > 1:
            fig, axes = plt.subplots(2, 1, figsize=(6, 6.5), squeeze=False, sharex=True)
            self._curve_axes(axes[0, 0], axes[1, 0], sorted(fig10, key=lambda n: self.settings[n].cp),
                             lambda s: f"crossover rate {s.cp:g}")
            axes[0, 0].set_title(f"2-D area selection, mutation rate {BASE_MP:g}")
            fig.suptitle(f"Fig. 10: results of crossover rate ({scale})")
            written.append(_save(fig, self.out / "fig10.png"))
        fig11 = [n for n in self.data if self.settings[n].cp == BASE_CP
                 and self.settings[n].mp == BASE_MP]
        if len(fig11) > 1:
            fig, axes = plt.subplots(2, 1, figsize=(6, 6.5), squeeze=False, sharex=True)
            self._curve_axes(axes[0, 0], axes[1, 0], fig11, lambda s: METHOD_LABEL[s.method])
            axes[0, 0].set_title(f"competition methods, cp {BASE_CP:g}, mp {BASE_MP:g}")
            fig.suptitle(f"Fig. 11: reward value in each generation ({scale})")
            written.append(_save(fig, self.out / "fig11.png"))
        return written

    def _scale_note(self) -> str:
        sp = self.sweep.spec
        return f"{sp.runs} runs x {sp.generations} generations"

    # -- Table 4 ------------------------------------------------------------------
    def _find(self, method: str, cp: float, mp: float) -> str | None:
        name = Setting(method, cp, mp).name
        return name if name in self.data else None

    def table4(self) -> tuple[list[dict[str, Any]], str]:
        """Table 4 rows and the Markdown text (table, reading, tests)."""
        rows = []
        for method in (*TOURNAMENTS, "total"):
            cells = []
            col1 = [self._find(method, BASE_CP, mp) for mp in FIG9_MP]
            col2 = [self._find(method, cp, BASE_MP) for cp in FIG10_CP]
            col3 = [self._find(method, BASE_CP, BASE_MP)]
            for names in (col1, col2, col3):
                if all(names):
                    cells.append(self._pooled([self.data[n]["final"] for n in names]))
                else:
                    cells.append(None)
            if all(c is None for c in cells):
                continue
            paper = PAPER_TABLE4.get(method, (None, None, None))
            row: dict[str, Any] = {"method": method, "generations": self.sweep.spec.generations,
                                   "runs": self.sweep.spec.runs}
            for col, cell, p in zip(COLUMNS, cells, paper):
                row[f"{col} ours"] = None if cell is None else round(cell[0], 2)
                row[f"{col} ours 95% CI"] = None if cell is None else \
                    f"[{cell[1]:.2f}, {cell[2]:.2f}]"
                row[f"{col} paper"] = p
            rows.append(row)
        md = io.StringIO()
        md.write(f"### Table 4: final team reward ({self._scale_note()})\n\n")
        md.write("| method | " + " | ".join(f"{c} ours [95% CI] | paper" for c in COLUMNS) + " |\n")
        md.write("|---|" + "---|---|" * len(COLUMNS) + "\n")
        for r in rows:
            cells = []
            for c in COLUMNS:
                ours = "n/a" if r[f"{c} ours"] is None else \
                    f"{r[f'{c} ours']:.1f} {r[f'{c} ours 95% CI']}"
                paper = "-" if r[f"{c} paper"] is None else str(r[f"{c} paper"])
                cells.append(f"{ours} | {paper}")
            md.write(f"| {METHOD_LABEL[r['method']]} | " + " | ".join(cells) + " |\n")
        md.write(
            "\nReward = team reward (sum of the 20 robots' f1 + f2 over the 20-step "
            f"episode) averaged over the last {FINAL_SHARE:.0%} of generations, then over runs. "
            "(cp=0.6): mean over mutation rates 0 / 0.03 / 0.07 at cp 0.6 (Fig. 9); "
            "(mp=0.03): mean over crossover rates 0.3 / 0.6 / 0.8 at mp 0.03 (Fig. 10, "
            "2-D area only, n/a elsewhere); (cp=0.6, mp=0.03): that one configuration. "
            "A column mean's CI combines the configurations' standard errors.\n")
        md.write(self._tests_md())
        return rows, md.getvalue()

    @staticmethod
    def _pooled(finals: list[np.ndarray]) -> tuple[float, float, float]:
        """Mean of configuration means and a CI from their standard errors."""
        means = [float(f.mean()) for f in finals]
        if any(len(f) < 2 for f in finals):
            m = float(np.mean(means))
            return m, m, m
        se = math.sqrt(sum(f.var(ddof=1) / len(f) for f in finals)) / len(finals)
        df = min(len(f) for f in finals) - 1
        half = stats.t_quantile(0.975, df) * se
        m = float(np.mean(means))
        return m, max(0.0, m - half), m + half  # a reward is never negative

    def _tests_md(self) -> str:
        out = io.StringIO()
        groups = []
        for mp in FIG9_MP:
            names = [n for n in (self._find(m, BASE_CP, mp) for m in (*TOURNAMENTS, "total")) if n]
            if len(names) >= 2:
                groups.append((f"cp {BASE_CP:g}, mp {mp:g}", names))
        if not groups:
            return ""
        self.summary["tests"] = {}
        out.write("\n### Differences between methods (final reward per run)\n\n")
        out.write("Kruskal-Wallis across the methods, then pairwise two-sided Mann-Whitney U "
                  "tests with Holm's correction within each setting.\n\n")
        out.write("| setting | comparison | mean difference | test statistic | p | "
                  "p (Holm) |\n|---|---|---|---|---|---|\n")
        for label, names in groups:
            finals = [self.data[n]["final"] for n in names]
            rec: dict[str, Any] = {}
            if all(len(f) >= 2 for f in finals):
                h, p = stats.kruskal(*finals)
                rec["kruskal"] = {"H": h, "p": p, "configs": names}
                short = ", ".join(METHOD_SHORT[self.settings[n].method] for n in names)
                out.write(f"| {label} | all: {short} | | H = {h:.2f} | {p:.3g} | |\n")
            pairs, ps = [], []
            for i in range(len(names)):
                for j in range(i + 1, len(names)):
                    u, p = stats.mann_whitney(finals[i], finals[j])
                    pairs.append((names[i], names[j], u, float(finals[i].mean() - finals[j].mean())))
                    ps.append(p)
            adj = stats.holm(ps)
            rec["pairs"] = []
            for (a, b, u, diff), p, pa in zip(pairs, ps, adj):
                ma, mb = METHOD_SHORT[self.settings[a].method], METHOD_SHORT[self.settings[b].method]
                out.write(f"| {label} | {ma} vs {mb} | {diff:+.2f} | U = {u:.0f} | {p:.3g} | "
                          f"{pa:.3g} |\n")
                rec["pairs"].append({"a": a, "b": b, "U": u, "mean_diff": diff, "p": p,
                                     "p_holm": pa})
            self.summary["tests"][label] = rec
        return out.getvalue()

    def write_table4(self) -> str:
        """``table4.md`` and ``table4.csv``; returns the Markdown."""
        rows, md = self.table4()
        atomic_write_text(self.out / "table4.md", md)
        _write_csv(self.out / "table4.csv", rows)
        self.summary["table4"] = rows
        return md

    # -- phases -------------------------------------------------------------------
    def write_all(self, timing: dict[str, Any] | None = None, phases: bool = True,
                  robustness: bool = True) -> dict[str, Any]:
        """Every output; returns the summary (also ``summary.json``)."""
        self.write_curves()
        self.summary["figures"] = self.write_figures()
        self.write_table4()
        if phases:
            self.write_phases()
        if robustness:
            self.write_robustness()
        sp = self.sweep.spec
        steps = sum(agent_steps_per_generation(EvolveConfig.from_dict(d["config"]))
                    * d["metrics"].shape[0] * d["metrics"].shape[1] for d in self.data.values())
        compute = sum(d["wall_s"] for d in self.data.values())
        self.summary["sweep"] = sp.to_dict()
        self.summary["agent_steps"] = int(steps)
        self.summary["chunk_compute_s"] = compute
        self.summary["agent_steps_per_compute_s"] = steps / compute if compute else None
        return self.write_summary(timing)

    def write_summary(self, timing: dict[str, Any] | None = None) -> dict[str, Any]:
        """``summary.json`` (with the sweep's ``timing`` if given); returns the summary."""
        if timing:
            self.summary["timing"] = timing
        atomic_write_text(self.out / "summary.json",
                          json.dumps(self.summary, indent=1, sort_keys=True, default=_jsonable)
                          + "\n")
        return self.summary


def smooth(y: np.ndarray, width: int = 5) -> np.ndarray:
    """Centred moving average over ``width`` blocks (shorter at the ends)."""
    y = np.asarray(y, np.float64)
    if len(y) < 3 or width <= 1:
        return y
    k = np.ones(width)
    num = np.convolve(y, k, mode="same")
    den = np.convolve(np.ones_like(y), k, mode="same")
    return num / den


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON: {type(o)}")
