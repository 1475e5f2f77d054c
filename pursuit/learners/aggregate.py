"""Aggregates over training runs, the way the field reports them, computed by ``rliable``.

A run's score is its mean over the held-out episodes (team reward, capture rate). Over the
runs of each learner: the interquartile mean (IQM: the mean of the middle 50% of runs) and the
mean, each with a 95% stratified-bootstrap confidence interval (one task, so the bootstrap
resamples runs); the probability of improvement P(X > Y) (a random run of X scores above a
random run of Y: the Mann-Whitney U statistic over the pairs), with its bootstrap CI;
performance profiles (the fraction of runs scoring above each threshold); and
sample-efficiency curves (each run's curve interpolated onto a common grid, then the IQM over
runs at every point, with its bootstrap band). The bootstrap draws from numpy's global
generator seeded for the call (and restored after), so the same runs give the same intervals.

Writes ``aggregates.csv``/``.md`` (with the probabilities of improvement),
``probability_of_improvement.csv``, ``performance_profiles.csv``/``.png`` and
``sample_efficiency.csv``/``.png``.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_common.atomic import atomic_savefig, atomic_write_csv, atomic_write_text

METRICS = (("team_reward", "team reward"), ("capture_rate", "capture rate"))
#: The probability-of-improvement pairs (learner names): X over Y.
PAIRS = (("ga", "mappo"), ("ga", "ippo"), ("mappo", "ippo"))
GRID_POINTS = 25


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError:
        raise ValueError("the aggregates need rliable: pip install 'pursuit-toolkit[compare]'") from None
    # Where a caller hands rliable a RandomState, arch warns that it deprecates them; the
    # notice says nothing about the numbers, so it is kept out of every sweep's output.
    warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
    return library, metrics


@contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """numpy's global generator seeded for the block, then restored: rliable's stratified
    bootstrap draws its indices from ``np.random`` (not from the ``random_state`` it takes),
    so this is what makes the same runs give the same intervals."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def iqm(scores: np.ndarray) -> float:
    """rliable's interquartile mean of a score array (every entry one run)."""
    _, metrics = _rliable()
    return float(metrics.aggregate_iqm(np.asarray(scores, dtype=np.float64).reshape(-1, 1)))


def interval_estimates(scores: dict[str, np.ndarray], reps: int = 2000, seed: int = 0
                       ) -> dict[str, dict[str, float]]:
    """IQM and mean of each learner's run scores with 95% stratified-bootstrap CIs.

    ``scores``: learner -> one score per run. Returns learner -> ``iqm``, ``iqm_ci_low``,
    ``iqm_ci_high``, ``mean``, ``mean_ci_low``, ``mean_ci_high``, ``runs``.
    """
    library, metrics = _rliable()
    data = {k: np.asarray(v, dtype=np.float64).reshape(-1, 1) for k, v in scores.items()}

    def both(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    with _seeded(seed):
        point, ci = library.get_interval_estimates(data, both, reps=reps)
    return {k: {"runs": int(len(data[k])), "iqm": float(point[k][0]), "iqm_ci_low": float(ci[k][0, 0]),
                "iqm_ci_high": float(ci[k][1, 0]), "mean": float(point[k][1]),
                "mean_ci_low": float(ci[k][0, 1]), "mean_ci_high": float(ci[k][1, 1])}
            for k in data}


def probability_of_improvement(x: np.ndarray, y: np.ndarray, reps: int = 2000, seed: int = 0
                               ) -> dict[str, float]:
    """P(X > Y) over runs (ties count half) with its 95% bootstrap CI (runs of X and Y
    resampled independently)."""
    library, metrics = _rliable()
    pair = [np.asarray(x, dtype=np.float64).reshape(-1, 1), np.asarray(y, dtype=np.float64).reshape(-1, 1)]
    with _seeded(seed):
        point, ci = library.get_interval_estimates({"p": pair}, metrics.probability_of_improvement,
                                                   reps=reps)
    return {"p": float(point["p"]), "ci_low": float(np.ravel(ci["p"])[0]),
            "ci_high": float(np.ravel(ci["p"])[1])}


def curve_band(runs: list[tuple[np.ndarray, np.ndarray]], reps: int = 2000, seed: int = 0,
               points: int = GRID_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(x, IQM, CI low, CI high) over the runs' curves on a common log-spaced grid inside the
    range every run covers; ``None`` if that range is empty (or a run has under 2 points)."""
    library, metrics = _rliable()
    runs = [(np.asarray(x, float), np.asarray(y, float)) for x, y in runs if len(x) >= 2]
    if not runs:
        return None
    lo, hi = max(x[0] for x, _ in runs), min(x[-1] for x, _ in runs)
    if not (lo > 0 and hi > lo):
        return None
    grid = np.geomspace(lo, hi, points)
    ys = np.array([np.interp(grid, x, y) for x, y in runs])[:, None, :]  # (runs, 1 task, points)

    def per_point(s: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(s[..., j]) for j in range(s.shape[-1])])

    with _seeded(seed):
        point, ci = library.get_interval_estimates({"c": ys}, per_point, reps=reps)
    return grid, point["c"], ci["c"][0], ci["c"][1]


def _by_learner(results: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault(r["record"]["learner"], []).append(r)
    return groups


def aggregates(results: list[dict[str, Any]], reps: int = 2000, seed: int = 0
               ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The aggregate rows (one per learner) and the probability-of-improvement rows."""
    groups = _by_learner(results)
    rows = []
    est = {m: interval_estimates({k: [r["record"][m] for r in g] for k, g in groups.items()}, reps, seed)
           for m, _ in METRICS}
    for name, g in groups.items():
        rec = g[0]["record"]
        row: dict[str, Any] = {"learner": name, "label": rec["label"], "runs": len(g),
                               "seeds": " ".join(str(r["record"]["seed"]) for r in g)}
        for m, _ in METRICS:
            row.update({f"{m}_{k}": v for k, v in est[m][name].items() if k != "runs"})
        for k in ("env_steps", "cpu_seconds", "wall_seconds"):
            vals = [r["record"][k] for r in g if r["record"].get(k) is not None]
            row[f"median_{k}"] = float(np.median(vals)) if vals else None
        rows.append(row)
    poi = []
    for x, y in PAIRS:
        if x in groups and y in groups:
            for m, _ in METRICS:
                p = probability_of_improvement([r["record"][m] for r in groups[x]],
                                               [r["record"][m] for r in groups[y]], reps, seed)
                poi.append({"x": groups[x][0]["record"]["label"], "y": groups[y][0]["record"]["label"],
                            "metric": m, "runs_x": len(groups[x]), "runs_y": len(groups[y]), **p})
    return rows, poi


def _ci(r: dict[str, Any], key: str, digits: int) -> str:
    return f"{r[key]:.{digits}f} [{r[key + '_ci_low']:.{digits}f}, {r[key + '_ci_high']:.{digits}f}]"


def markdown(rows: list[dict[str, Any]], poi: list[dict[str, Any]], reps: int) -> str:
    """The aggregates and the probabilities of improvement as markdown tables."""
    lines = [f"IQM and mean over training runs (each run: its mean over the held-out episodes), "
             f"95% stratified-bootstrap CIs ({reps} resamples, rliable). A learner with one run "
             f"(the scripted teams) has a zero-width interval.", "",
             "| learner | runs | team reward IQM [95% CI] | team reward mean [95% CI] | "
             "capture rate IQM [95% CI] | capture rate mean [95% CI] | median training env steps | "
             "median training CPU s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [_ci(r, f"{m}_{a}", 1 if m == "team_reward" else 3)
                 for m, _ in METRICS for a in ("iqm", "mean")]
        cells += ["" if r[k] is None else f"{r[k]:,.0f}" for k in ("median_env_steps", "median_cpu_seconds")]
        lines.append(f"| {r['label']} | {r['runs']} | " + " | ".join(cells) + " |")
    if poi:
        lines += ["", "Probability of improvement P(X > Y) over training runs, 95% bootstrap CI:", "",
                  "| X | Y | metric | runs X / Y | P(X > Y) [95% CI] |", "|---|---|---|---|---|"]
        lines += [f"| {p['x']} | {p['y']} | {p['metric'].replace('_', ' ')} | {p['runs_x']} / "
                  f"{p['runs_y']} | {p['p']:.2f} [{p['ci_low']:.2f}, {p['ci_high']:.2f}] |" for p in poi]
    return "\n".join(lines) + "\n"


def performance_profiles(results: list[dict[str, Any]], out: Path, reps: int = 2000,
                         seed: int = 0) -> None:
    """``performance_profiles.csv`` (fraction of runs above each threshold) and the figure,
    for team reward and capture rate side by side (rliable's profile and bootstrap band)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from rliable import library, plot_utils

    groups = _by_learner(results)
    labels = {k: g[0]["record"]["label"] for k, g in groups.items()}
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), squeeze=False)
    rows = []
    for ax, (m, title) in zip(axes[0], METRICS, strict=True):
        data = {labels[k]: np.array([r["record"][m] for r in g], float).reshape(-1, 1)
                for k, g in groups.items()}
        top = max(float(v.max()) for v in data.values())
        taus = np.linspace(0.0, 1.0 if m == "capture_rate" else max(1.0, top * 1.05), 41)
        with _seeded(seed):
            prof, cis = library.create_performance_profile(data, taus, reps=reps)
        for k, v in prof.items():
            rows += [{"learner": k, "metric": m, "tau": float(t), "fraction_above": float(f)}
                     for t, f in zip(taus, v, strict=True)]
        # tab20's even entries first: neighbouring rows get distinct hues, not light/dark pairs
        order = np.r_[0:20:2, 1:20:2]
        colors = dict(zip(data, plt.get_cmap("tab20")(order[np.arange(len(data)) % 20]), strict=True))
        plot_utils.plot_performance_profiles(prof, taus, performance_profile_cis=cis, colors=colors,
                                             ax=ax, xlabel=f"held-out {title} (threshold)",
                                             ylabel="fraction of runs above")
        ax.set_title(title)
    handles = [plt.Line2D([], [], color=c, lw=2) for c in colors.values()]
    fig.legend(handles, list(colors), loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    atomic_savefig(fig, out / "performance_profiles.png", dpi=110)
    plt.close(fig)
    atomic_write_csv(out / "performance_profiles.csv", rows)


def sample_efficiency(results: list[dict[str, Any]], out: Path, reps: int = 2000, seed: int = 0) -> None:
    """``sample_efficiency.csv`` and ``.png``: the IQM over runs of the held-out score against
    training env steps and CPU seconds (log x), with the bootstrap band; scripted teams as
    horizontal lines; a learner whose curves do not overlap shows its runs' points."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    groups = _by_learner(results)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5), squeeze=False)
    colors = plt.get_cmap("tab10")(np.arange(max(1, len(groups))) % 10)
    rows = []
    for col, xkey in enumerate(("env_steps", "cpu_seconds")):
        for row, (m, title) in enumerate(METRICS):
            ax, ykey = axes[row, col], f"eval_{m}"
            for color, g in zip(colors, groups.values(), strict=False):
                label = g[0]["record"]["label"]
                if g[0]["record"]["kind"] == "scripted":
                    ax.axhline(g[0]["record"][m], color="grey", lw=1, ls=":")
                    ax.annotate(label, (0.01, g[0]["record"][m]), xycoords=("axes fraction", "data"),
                                fontsize=7, color="grey")
                    continue
                per_run = []
                for r in g:
                    pts = sorted((float(p[xkey]), float(p[ykey])) for p in r["curve"]
                                 if p.get(xkey) is not None and p.get(ykey) is not None
                                 and float(p[xkey]) > 0)
                    if pts:
                        a = np.array(pts)
                        per_run.append((a[:, 0], a[:, 1]))
                if not per_run:
                    continue
                band = curve_band(per_run, reps, seed)
                tag = f"{label} ({len(per_run)} runs)"
                if band is None:
                    xs = np.concatenate([x for x, _ in per_run])
                    ys = np.concatenate([y for _, y in per_run])
                    ax.scatter(xs, ys, color=color, s=12, label=tag)
                    continue
                x, mid, lo, hi = band
                ax.plot(x, mid, color=color, lw=1.8, label=tag)
                ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
                rows += [{"learner": label, "x_axis": xkey, "metric": m, "x": float(a), "iqm": float(b),
                          "ci_low": float(c), "ci_high": float(d), "runs": len(per_run)}
                         for a, b, c, d in zip(x, mid, lo, hi, strict=True)]
            ax.set_xscale("log")
            ax.set_xlabel("training " + xkey.replace("_", " ").replace("cpu", "CPU"))
            ax.set_ylabel(f"held-out {title}")
            if m == "capture_rate":
                ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("IQM over training runs of the held-out score during training, 95% bootstrap "
                 "band (rliable); dotted: scripted teams", fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 0.97))
    atomic_savefig(fig, out / "sample_efficiency.png", dpi=110)
    plt.close(fig)
    if rows:
        atomic_write_csv(out / "sample_efficiency.csv", rows)
    else:
        atomic_write_text(out / "sample_efficiency.csv",
                          "learner,x_axis,metric,x,iqm,ci_low,ci_high,runs\n")


def write_all(results: list[dict[str, Any]], out: Path, reps: int = 2000, seed: int = 0) -> str:
    """Every aggregate output into ``out``; returns the markdown."""
    rows, poi = aggregates(results, reps, seed)
    atomic_write_csv(out / "aggregates.csv", rows)
    if poi:
        atomic_write_csv(out / "probability_of_improvement.csv", poi)
    text = markdown(rows, poi, reps)
    atomic_write_text(out / "aggregates.md", text)
    performance_profiles(results, out, reps, seed)
    sample_efficiency(results, out, reps, seed)
    return text
