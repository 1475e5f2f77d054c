"""Compare teams on the same held-out seeds: one table (Markdown, CSV) and one plot.

:func:`compare` plays every team for the same episodes (episode ``e`` is world
``e`` of ``seed``'s sequence, see :func:`~pursuit_env.evaluate.run_episodes`),
so all teams meet identical initial placements. Team specs (scripted names,
saved models, run folders) are resolved by ``pursuit.teams``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_common.atomic import atomic_savefig, atomic_write_csv, atomic_write_text
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import HELD_OUT_SEED, TeamPolicy, run_episodes, summarize

#: Default evaluation seed: the one held-out protocol's
#: (:data:`pursuit_env.evaluate.HELD_OUT_SEED`, that of ``pursuit eval`` and of
#: every learner's final score), so a comparison row and ``pursuit eval`` agree.
EVAL_SEED = HELD_OUT_SEED

#: (row key, summary key, column title)
COLUMNS = (
    ("team_reward", "team_reward", "team reward"),
    ("captured_steps", "captured_steps", "captured steps"),
    ("capture_events", "capture_events", "capture events"),
    ("capture_rate", "captured", "capture rate"),
)
COST_KEYS = ("env_steps", "agent_steps", "wall_seconds", "cpu_seconds")


def compare(
    teams: dict[str, TeamPolicy],
    config: PursuitConfig | None = None,
    episodes: int = 1000,
    seed: int = EVAL_SEED,
    out_dir: str | os.PathLike = "results/compare",
    costs: dict[str, dict] | None = None,
    batch: int = 256,
    games: dict[str, PursuitConfig] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate every team on the same episodes; write compare.md/.csv/.png in ``out_dir``.

    Args:
        teams: label -> team policy, in table order.
        games: label -> the game that team plays, where it is not ``config``:
            the same world with the team's own inputs (observation, sensor
            range; ``pursuit.teams.saved_game``), so the placements and moves
            are those of ``config`` for every team.
        costs: label -> training cost (``env_steps``, ``agent_steps``,
            ``wall_seconds``, ``cpu_seconds``: the training process's CPU time,
            every thread counted) for the learners; missing entries print as ``-``.
    Returns:
        one row per team: ``team``, ``episodes``, for each metric ``<m>``
        (team_reward, captured_steps, capture_events, capture_rate) the keys
        ``<m>``, ``<m>_ci_low``, ``<m>_ci_high``; the cost keys (None when
        unknown) and ``eval_seconds``.
    """
    if not teams:
        raise ValueError("compare needs at least one team")
    cfg = config or PursuitConfig()
    costs = costs or {}
    rows = []
    for label, policy in teams.items():
        t0 = time.perf_counter()
        game = (games or {}).get(label, cfg)
        summary = summarize(run_episodes(policy, game, episodes, seed, batch), game)
        row: dict[str, Any] = {"team": label, "episodes": summary["episodes"]}
        for key, skey, _ in COLUMNS:
            s = summary[skey]
            # Student-t CI (the capture rate's: Wilson), clipped to the metric's range by summarize
            row[key] = s["mean"]
            row[f"{key}_ci_low"], row[f"{key}_ci_high"] = s["ci_low"], s["ci_high"]
        cost = costs.get(label) or {}
        for k in COST_KEYS:
            row[k] = cost.get(k)
        row["eval_seconds"] = round(time.perf_counter() - t0, 3)
        rows.append(row)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "compare.csv")
    inputs = {label: g for label, g in (games or {}).items() if g != cfg}
    atomic_write_text(out / "compare.md", markdown_table(rows, cfg, episodes, seed, inputs))
    plot(rows, out / "compare.png", episodes, seed)
    return rows


def write_csv(rows: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """All row fields as CSV (empty cells for unknown costs)."""
    atomic_write_csv(path, rows)


def _fmt(x: float, digits: int) -> str:
    return f"{x:.{digits}f}"


def _cell(row: dict[str, Any], key: str, digits: int) -> str:
    return (f"{_fmt(row[key], digits)} [{_fmt(row[key + '_ci_low'], digits)}, "
            f"{_fmt(row[key + '_ci_high'], digits)}]")


def _int_or_dash(v: Any) -> str:
    return "-" if v is None else f"{int(v):,}"


def _seconds_or_dash(v: Any) -> str:
    if v is None:
        return "-"
    return f"{float(v):.1f}" if float(v) < 10 else f"{float(v):,.0f}"  # tiny runs: not "0"


def markdown_table(rows: list[dict[str, Any]], config: PursuitConfig, episodes: int,
                   seed: int, inputs: dict[str, PursuitConfig] | None = None) -> str:
    """The Markdown table: mean [95% CI] per metric, then the training cost.

    ``inputs``: label -> the game of a team that reads its own inputs (named
    under the game line).
    """
    lines = [
        f"Each team: {episodes} episodes, evaluation seed {seed} (the same placements for "
        f"every team); mean [95% CI] (Student-t, clipped to the metric's range; Wilson for "
        f"the capture rate).",
        f"Game: {config.shape[0]}x{config.shape[1]} torus, {config.n_predators} predators, "
        f"{config.n_prey} prey, {config.max_cycles} steps, move order {config.move_order}, "
        f"observation {config.observation}, sensor range {config.sensor_range}.",
        *(f"{label} reads its own inputs: observation {g.observation}, sensor range "
          f"{g.sensor_range}." for label, g in (inputs or {}).items()),
        "",
        "| team | team reward | captured steps | capture events | capture rate "
        "| training env steps | training agent-steps | training wall s | training CPU s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['team']} | {_cell(r, 'team_reward', 1)} | {_cell(r, 'captured_steps', 2)} "
            f"| {_cell(r, 'capture_events', 2)} | {_cell(r, 'capture_rate', 3)} "
            f"| {_int_or_dash(r['env_steps'])} | {_int_or_dash(r['agent_steps'])} "
            f"| {_seconds_or_dash(r.get('wall_seconds'))} | {_seconds_or_dash(r.get('cpu_seconds'))} |"
        )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: str | os.PathLike, episodes: int, seed: int) -> None:
    """One figure, four bar panels (2 x 2, one per metric) with 95% CI error bars."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    labels = [r["team"] for r in rows]
    x = np.arange(len(rows))
    width = max(7.0, 0.55 * len(rows) + 3)
    fig, axes = plt.subplots(2, 2, figsize=(width, 7.5), squeeze=False)
    colors = plt.get_cmap("tab10")(np.arange(len(rows)) % 10)
    for ax, (key, _, title) in zip(axes.ravel(), COLUMNS):
        mean = np.array([r[key] for r in rows], dtype=float)
        lo = mean - np.array([r[f"{key}_ci_low"] for r in rows], dtype=float)
        hi = np.array([r[f"{key}_ci_high"] for r in rows], dtype=float) - mean
        ax.bar(x, mean, yerr=np.vstack([lo, hi]), capsize=3, color=colors)
        ax.set_title(title)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=45, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        if key == "capture_rate":
            ax.set_ylim(0, 1.05)
    fig.suptitle(f"{episodes} episodes per team, seed {seed}, 95% CI", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
