"""``reward.png`` of a MARL run: held-out team reward and capture rate against agent-steps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pursuit_common.atomic import atomic_savefig


def plot_rewards(rows: list[dict[str, Any]], path: Path, title: str, stage_starts: list[int]) -> None:
    """Held-out team reward and capture rate against agent-steps; stage changes as lines."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ev = [r for r in rows if "eval_team_reward" in r]
    fig, ax = plt.subplots(figsize=(7, 4))
    if ev:
        x = [r["agent_steps"] for r in ev]
        ax.plot(x, [r["eval_team_reward"] for r in ev], label="team reward (held out)")
        ax2 = ax.twinx()
        ax2.plot(x, [100 * r["eval_capture_rate"] for r in ev], color="tab:orange",
                 label="capture rate %")
        ax2.set_ylabel("capture rate (%)")
        ax2.set_ylim(0, 100)
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", fontsize=8)
    for k, s in enumerate(stage_starts):
        ax.axvline(s, color="grey", ls="--", lw=1)
        ax.text(s, ax.get_ylim()[1], f" stage {k + 2}", va="top", fontsize=8, color="grey")
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("team reward")
    ax.set_title(title)
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)


__all__ = ["plot_rewards"]
