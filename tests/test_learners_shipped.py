"""The comparison shipped in ``results/learners/``: it holds every learner at its catalog seed
count, its tables were made from its records, and the README and docs show those tables."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pursuit.learners import aggregate, rings
from pursuit.learners.catalog import LEARNERS

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "results" / "learners"

pytest.importorskip("rliable")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _tables(text: str) -> list[list[str]]:
    out: list[list[str]] = []
    cur: list[str] = []
    for line in text.splitlines():
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            out.append(cur)
            cur = []
    return out + ([cur] if cur else [])


def test_every_learner_has_its_catalog_seed_count():
    runs = _rows(SHIPPED / "runs.csv")
    for who in LEARNERS:
        seeds = sorted(int(r["seed"]) for r in runs if r["learner"] == who.name)
        assert seeds == list(range(who.seeds)), who.name  # a scripted team: one row, seed 0
    by = {w.name: w.seeds for w in LEARNERS}
    assert by["ga"] >= 10 and by["mappo"] >= 10 and by["ippo"] >= 10 and by["rllib_ppo"] >= 3
    assert min(by[n] for n in ("qmix", "ppo", "ppo_scratch", "dqn", "cmaes", "map_elites")) >= 5


def test_runs_table_is_the_records():
    runs = {(r["learner"], r["seed"]): r for r in _rows(SHIPPED / "runs.csv")}
    records = [json.loads(p.read_text())["record"] for p in (SHIPPED / "results").glob("*.json")]
    assert len(records) == len(runs)
    for rec in records:
        row = runs[(rec["learner"], str(rec["seed"]))]
        assert float(row["team_reward"]) == pytest.approx(rec["team_reward"])
        assert float(row["capture_rate"]) == pytest.approx(rec["capture_rate"])
        assert rec["episodes"] == 1000 and rec["eval_seed"] == 777
        assert (rec["numba_threads"], rec["torch_threads"]) == (1, 1)


def test_aggregates_are_the_runs_iqm_and_mean():
    runs = _rows(SHIPPED / "runs.csv")
    for row in _rows(SHIPPED / "aggregates.csv"):
        scores = [float(r["team_reward"]) for r in runs if r["learner"] == row["learner"]]
        assert int(row["runs"]) == len(scores)
        assert float(row["team_reward_iqm"]) == pytest.approx(aggregate.iqm(scores), abs=1e-3)
        assert float(row["team_reward_mean"]) == pytest.approx(np.mean(scores), abs=1e-3)
        low, high = float(row["team_reward_iqm_ci_low"]), float(row["team_reward_iqm_ci_high"])
        assert low <= float(row["team_reward_iqm"]) <= high


def test_ring_table_is_the_records():
    records = [json.loads(p.read_text())["record"] for p in (SHIPPED / "results").glob("*.json")]
    shipped = _tables((SHIPPED / "rings.md").read_text())[0]
    assert sorted(_tables(rings.markdown(rings.table(records)))[0]) == sorted(shipped)


@pytest.mark.parametrize("doc", ["README.md", "docs/baselines.md"])
def test_docs_show_the_shipped_tables(doc):
    text = (ROOT / doc).read_text()
    shown = ["\n".join(t) for t in _tables(text)]
    agg, poi = _tables((SHIPPED / "aggregates.md").read_text())[:2]
    assert "\n".join(agg) in shown and "\n".join(poi) in shown
    if doc == "docs/baselines.md":
        assert "\n".join(_tables((SHIPPED / "rings.md").read_text())[0]) in shown
