"""Compare teams on the same held-out seeds: one table (Markdown, CSV) and one plot.

:func:`compare` plays every team for the same episodes (episode ``e`` is world
``e`` of ``seed``'s sequence, see :func:`~pursuit_env.evaluate.run_episodes`),
so all teams meet identical initial placements. :func:`resolve_team` turns a
command-line spec into a team: a scripted name, a saved SB3 model, or an
evolved team (through ``evolution.teams.load_team``).
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.atomic import atomic_savefig, atomic_write, atomic_write_text
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import TeamPolicy, run_episodes, summarize

#: Default evaluation seed. Training (``pursuit baseline train``, the GA) uses
#: small seeds; this one is kept for evaluation only ("held out").
EVAL_SEED = 1_000_003

#: (row key, summary key, column title)
COLUMNS = (
    ("team_reward", "team_reward", "team reward"),
    ("captured_steps", "captured_steps", "captured steps"),
    ("capture_events", "capture_events", "capture events"),
    ("capture_rate", "captured", "capture rate"),
)
COST_KEYS = ("env_steps", "agent_steps", "wall_seconds")


def compare(
    teams: dict[str, TeamPolicy],
    config: PursuitConfig | None = None,
    episodes: int = 1000,
    seed: int = EVAL_SEED,
    out_dir: str | os.PathLike = "results/compare",
    costs: dict[str, dict] | None = None,
    batch: int = 256,
) -> list[dict[str, Any]]:
    """Evaluate every team on the same episodes; write compare.md/.csv/.png in ``out_dir``.

    Args:
        teams: label -> team policy, in table order.
        costs: label -> training cost (``env_steps``, ``agent_steps``,
            ``wall_seconds``) for the learners; missing entries print as ``-``.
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
        summary = summarize(run_episodes(policy, cfg, episodes, seed, batch))
        row: dict[str, Any] = {"team": label, "episodes": summary["episodes"]}
        for key, skey, _ in COLUMNS:
            s = summary[skey]
            # normal-approximation CI, clipped to the metric's range (>= 0; a rate <= 1)
            row[key] = s["mean"]
            row[f"{key}_ci_low"] = max(0.0, s["ci_low"])
            row[f"{key}_ci_high"] = min(1.0, s["ci_high"]) if key == "capture_rate" else s["ci_high"]
        cost = costs.get(label) or {}
        for k in COST_KEYS:
            row[k] = cost.get(k)
        row["eval_seconds"] = round(time.perf_counter() - t0, 3)
        rows.append(row)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "compare.csv")
    atomic_write_text(out / "compare.md", markdown_table(rows, cfg, episodes, seed))
    plot(rows, out / "compare.png", episodes, seed)
    return rows


def write_csv(rows: list[dict[str, Any]], path: str | os.PathLike) -> None:
    """All row fields as CSV (empty cells for unknown costs)."""
    fields = list(rows[0])

    def write(f: Any) -> None:
        w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: ("" if v is None else v) for k, v in row.items()})

    atomic_write(path, "w", write)


def _fmt(x: float, digits: int) -> str:
    return f"{x:.{digits}f}"


def _cell(row: dict[str, Any], key: str, digits: int) -> str:
    return (f"{_fmt(row[key], digits)} [{_fmt(row[key + '_ci_low'], digits)}, "
            f"{_fmt(row[key + '_ci_high'], digits)}]")


def _int_or_dash(v: Any) -> str:
    return "-" if v is None else f"{int(v):,}"


def markdown_table(rows: list[dict[str, Any]], config: PursuitConfig, episodes: int,
                   seed: int) -> str:
    """The Markdown table: mean [95% CI] per metric, then the training cost."""
    lines = [
        f"Each team: {episodes} episodes, evaluation seed {seed} (the same placements for "
        f"every team); mean [95% CI] (normal approximation, clipped at 0 and at 1 for the rate).",
        f"Game: {config.shape[0]}x{config.shape[1]} torus, {config.n_predators} predators, "
        f"{config.n_prey} prey, {config.max_cycles} steps, move order {config.move_order}.",
        "",
        "| team | team reward | captured steps | capture events | capture rate "
        "| training env steps | training agent-steps | training wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        wall = "-" if r["wall_seconds"] is None else f"{float(r['wall_seconds']):,.0f}"
        lines.append(
            f"| {r['team']} | {_cell(r, 'team_reward', 1)} | {_cell(r, 'captured_steps', 2)} "
            f"| {_cell(r, 'capture_events', 2)} | {_cell(r, 'capture_rate', 3)} "
            f"| {_int_or_dash(r['env_steps'])} | {_int_or_dash(r['agent_steps'])} | {wall} |"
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


# -- resolving command-line team specs -----------------------------------------------
def _split_label(spec: str) -> tuple[str | None, str]:
    """``"label=spec"`` -> (label, spec); a bare spec -> (None, spec)."""
    if "=" in spec:
        label, rest = spec.split("=", 1)
        if label and "/" not in label and os.sep not in label:
            return label, rest
    return None, spec


def _is_sb3_model(spec: str) -> bool:
    p = Path(spec)
    return (p.suffix == ".zip") or (p.is_dir() and (p / "model.zip").exists())


def resolve_team(spec: str, config: PursuitConfig, seed: int = 0
                 ) -> tuple[str, TeamPolicy, dict[str, Any] | None]:
    """A team from a spec: ``(label, policy, training cost or None)``.

    Specs, optionally prefixed ``label=``:

    - a scripted team name (``random``, ``greedy``, ``distributed``, or a
      ``distributed:`` variant, see :func:`baselines.scripted.make_team`);
    - a saved SB3 model: a ``.zip`` or a training directory holding
      ``model.zip`` (label: the algorithm, e.g. ``PPO``; cost from the sidecar);
    - a saved RLlib PPO folder (``rllib.json`` and ``checkpoint/``, see
      :mod:`baselines.rllib_agents`; label ``RLlib PPO``);
    - anything else is handed to ``evolution.teams.load_team(spec, config)``
      (an evolved team), if that module is installed.
    """
    from baselines import scripted

    label, body = _split_label(spec.strip())
    if not body:
        raise ValueError(f"empty team spec {spec!r}")
    head = body.split(":", 1)[0]
    if head in scripted.SCRIPTED_TEAMS:
        return label or body, scripted.make_team(body, config, seed), None
    from baselines import rllib_agents

    if rllib_agents.is_rllib_model(body):
        try:
            policy = rllib_agents.load_policy(body, config)
        except ImportError as exc:
            raise ValueError(f"team {body!r} is a saved RLlib model, which needs ray[rllib] and "
                             f"torch: {exc}") from None
        return label or "RLlib PPO", policy, rllib_agents.training_cost(body) or None
    if _is_sb3_model(body):
        try:
            from baselines import sb3_agents
        except ImportError as exc:
            raise ValueError(f"team {body!r} is a saved SB3 model, which needs the rl extra "
                             f"(torch, stable-baselines3): {exc}") from None
        policy = sb3_agents.load_policy(body, config)
        meta = getattr(policy, "meta", {})
        cost = sb3_agents.training_cost(body) or None
        return label or str(meta.get("algo", "sb3")).upper(), policy, cost
    try:
        from evolution.teams import load_team
    except ImportError:
        raise ValueError(
            f"team {body!r} is not a scripted team ({', '.join(scripted.SCRIPTED_TEAMS)}), "
            "not a saved SB3 model (.zip, or a directory with model.zip), and evolved teams "
            "need evolution.teams.load_team, which is not available in this install"
        ) from None
    team = load_team(body, config)
    if isinstance(team, tuple):  # load_team returns (policy, game)
        team = team[0]
    return label or f"evolved:{_evolved_name(body)}", team, _evolved_cost(body, team)


def _evolved_name(spec: str) -> str:
    p = Path(spec)
    return p.parent.name if p.name == "team.npz" else (p.stem if p.suffix else p.name)


def _evolved_cost(spec: str, team: Any) -> dict[str, Any] | None:
    """Training cost of an evolved team: an attribute, else its run folder's files.

    From ``summary.json``: ``env_steps``/``agent_steps`` if recorded, and the
    wall seconds. Without recorded env steps they are derived from
    ``config.json`` for class evaluation (RULES.md): each generation plays
    ``episodes_per_generation`` episodes for each class it evaluates (all of
    the population under total competition, the 16 of a tournament), plus the
    final pick of the best team (``population x final_episodes``), 20 steps
    (``max_cycles``) each.
    """
    for attr in ("training_cost", "cost"):
        c = getattr(team, attr, None)
        if isinstance(c, dict):
            return c
    p = Path(spec)
    folder = p if p.is_dir() else p.parent
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    cost = {"env_steps": summary.get("env_steps"), "agent_steps": summary.get("agent_steps"),
            "wall_seconds": summary.get("wall_seconds", summary.get("wall_seconds_this_session"))}
    if cost["env_steps"] is None:
        try:
            cfg = json.loads((folder / "config.json").read_text())
            if cfg.get("evaluation") == "class":
                per_gen = cfg["population"] if cfg["method"] == "total" else 16
                episodes = (int(summary.get("generations", cfg["generations"])) * per_gen
                            * int(cfg["episodes_per_generation"])
                            + int(cfg["population"]) * int(cfg.get("final_episodes", 0)))
                steps = int(cfg["env"]["max_cycles"])
                cost["env_steps"] = episodes * steps
                cost["agent_steps"] = episodes * steps * int(cfg["env"]["n_predators"])
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return {k: v for k, v in cost.items() if v is not None} or None


def resolve_teams(specs: list[str], config: PursuitConfig, seed: int = 0
                  ) -> tuple[dict[str, TeamPolicy], dict[str, dict]]:
    """Resolve every spec; repeated labels get ``#2``, ``#3`` suffixes."""
    teams: dict[str, TeamPolicy] = {}
    costs: dict[str, dict] = {}
    for spec in specs:
        label, policy, cost = resolve_team(spec, config, seed)
        base, k = label, 2
        while label in teams:
            label = f"{base} #{k}"
            k += 1
        teams[label] = policy
        if cost:
            costs[label] = cost
    return teams, costs

