"""What the robots of each run's held rings do (:mod:`pursuit_env.ring`), as record fields and
the per-learner table ``rings.csv`` / ``rings.md``.

A task counts the ring roles while it plays its held-out episodes, so the numbers come from the
very episodes of its score. A finished record without them (made before the count was part of
the record) gets them from its run folder when the folder still holds the trained team
(``pursuit.learners.sweep.LearnerSweep.count_rings``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pursuit_common.atomic import atomic_write_csv, atomic_write_text

#: Record fields of the ring count (``ring_summary``'s numbers, prefixed).
RING_FIELDS = ("ring_robot_steps", "ring_eat", "ring_push", "ring_other", "ring_non_eating",
               "ring_eat_reward_lost")
RING_COLUMNS = ("learner", "runs", "runs_counted", "runs_with_rings", "eat_min", "eat_max",
                "non_eating_min", "non_eating_max", "eat_reward_lost_median",
                "team_reward_plus_lost_median")


def fields(summary: dict[str, Any]) -> dict[str, Any]:
    """The record fields of a :func:`pursuit_env.ring.ring_summary`."""
    return {"ring_robot_steps": int(summary["ring_robot_steps"]), "ring_eat": summary["eat"],
            "ring_push": summary["push"], "ring_other": summary["other"],
            "ring_non_eating": summary["pushers_per_ring"],
            "ring_eat_reward_lost": summary["eat_reward_lost"]}


def counted(record: dict[str, Any]) -> bool:
    """Whether ``record`` holds a ring count."""
    return record.get("ring_eat") is not None


def table(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per learner (in table order): the spread over its counted runs that held a
    ring of the EAT share of held-ring robot-steps and of the non-eating robots a ring, and the
    medians over its counted runs of the EAT reward given up an episode and of team reward plus
    that."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(r["label"], []).append(r)
    rows = []
    for label, runs in by.items():
        ok = [r for r in runs if counted(r)]
        ringed = [r for r in ok if r["ring_robot_steps"] > 0]  # a share needs a held ring
        row: dict[str, Any] = {"learner": label, "runs": len(runs), "runs_counted": len(ok),
                               "runs_with_rings": len(ringed)}
        if ringed:
            eat = [r["ring_eat"] for r in ringed]
            idle = [r["ring_non_eating"] for r in ringed]
            row.update(eat_min=min(eat), eat_max=max(eat), non_eating_min=min(idle),
                       non_eating_max=max(idle))
        if ok:
            row.update(eat_reward_lost_median=float(np.median([r["ring_eat_reward_lost"] for r in ok])),
                       team_reward_plus_lost_median=float(np.median(
                           [r["team_reward"] + r["ring_eat_reward_lost"] for r in ok])))
        rows.append({k: row.get(k) for k in RING_COLUMNS})
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    """The ring table as markdown."""
    lines = ["| learner | runs counted | runs with held rings | EAT share of held-ring "
             "robot-steps, min-max | non-eating robots a ring, min-max | EAT reward given up an "
             "episode, median | team reward + what is given up, median |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [r["learner"], f"{r['runs_counted']} of {r['runs']}", str(r["runs_with_rings"])]
        cells += ([f"{r['eat_min']:.0%}-{r['eat_max']:.0%}",
                   f"{r['non_eating_min']:.2f}-{r['non_eating_max']:.2f}"]
                  if r["runs_with_rings"] else ["", ""])
        cells += ([f"{r['eat_reward_lost_median']:.1f}", f"{r['team_reward_plus_lost_median']:.1f}"]
                  if r["runs_counted"] else ["", ""])
        lines.append("| " + " | ".join(cells) + " |")
    return ("What the four robots of a held ring (the prey encircled on the same cell before and "
            "after a step) chose, over each run's held-out episodes (pursuit_env.ring); a run "
            "trained before the count was part of its record is counted only where its run "
            "folder still holds its team.\n\n" + "\n".join(lines) + "\n")


def write(records: list[dict[str, Any]], out: Path) -> list[dict[str, Any]]:
    """``rings.csv`` and ``rings.md`` in ``out``; returns the rows."""
    rows = table(records)
    if rows:
        atomic_write_csv(out / "rings.csv", rows)
    else:
        atomic_write_text(out / "rings.csv", ",".join(RING_COLUMNS) + "\n")
    atomic_write_text(out / "rings.md", markdown(rows))
    return rows
