"""scripts/compare_learners.py end to end at its tiny budget: train, reuse, compare, draw."""

from __future__ import annotations

import csv
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from evolution.run import read_snapshots
from evolution.teams import EvolvedTeam
from pursuit_env.evaluate import run_episodes

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("compare_learners", ROOT / "scripts" / "compare_learners.py")
cl = importlib.util.module_from_spec(_spec)
sys.modules["compare_learners"] = cl  # dataclasses look their module up there
_spec.loader.exec_module(cl)

pytestmark = pytest.mark.slow


def _has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_run_trains_compares_draws_and_then_reuses(tmp_path, capsys):
    # a subset for the test's time: the scripted teams, the GA, MAPPO and SB3 PPO where installed
    learners = ["random", "greedy", "ga"] + (["mappo"] if _has("benchmarl") else []) + (
        ["ppo"] if _has("stable_baselines3") else [])
    runs, out = tmp_path / "runs", tmp_path / "out"
    argv = ["--tiny", "--runs", str(runs), "--out", str(out), "--learners", ",".join(learners),
            "--seeds", "0,1"]
    assert cl.main(argv) == 0
    printed = capsys.readouterr().out
    assert "training into" in printed and "reusing" not in printed
    table = _rows(out / "compare.csv")
    labels = {n: cl.BY_NAME[n].label for n in learners}
    want = ["random", "greedy"] + [f"{labels[n]} seed {s}" for n in learners[2:] for s in (0, 1)]
    assert [r["team"] for r in table] == want
    for col in ("team_reward", "team_reward_ci_low", "team_reward_ci_high", "capture_rate",
                "env_steps", "agent_steps", "wall_seconds", "cpu_seconds"):
        assert col in table[0]
    for r in table:
        assert int(r["episodes"]) == 20
        assert float(r["team_reward_ci_low"]) <= float(r["team_reward"]) <= float(r["team_reward_ci_high"])
        if r["team"] in ("random", "greedy"):
            assert r["env_steps"] == r["cpu_seconds"] == ""  # nothing trained
        else:  # every learner's cost, CPU seconds included
            assert int(r["agent_steps"]) == 20 * int(r["env_steps"]) > 0
            assert float(r["wall_seconds"]) > 0 and float(r["cpu_seconds"]) > 0
    assert "| training CPU s |" in (out / "compare.md").read_text()
    for png in ("compare.png", "sample_efficiency.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    # the curves: every trained learner of the figure, both seeds, cost rising along each
    points = _rows(out / "sample_efficiency.csv")
    assert tuple(points[0]) == cl.CURVE_COLUMNS
    assert {(p["learner"], int(p["seed"])) for p in points} == {
        (labels[n], s) for n in learners[2:] for s in (0, 1)}
    for name in learners[2:]:
        for s in (0, 1):
            mine = [p for p in points if p["learner"] == labels[name] and int(p["seed"]) == s]
            steps = [int(p["env_steps"]) for p in mine]
            cpu = [float(p["cpu_seconds"]) for p in mine]
            assert len(mine) >= 2 and steps == sorted(steps) and cpu == sorted(cpu)
    # a GA point is its snapshot played on the curve's held-out episodes (8 with --tiny)
    snap = read_snapshots(runs / "ga_s1")[0]
    team = EvolvedTeam.load(snap["path"])
    m = run_episodes(team, team.env, 8, seed=cl.CURVE_SEED)
    first = next(p for p in points if p["learner"] == "GA default" and p["seed"] == "1")
    assert int(first["env_steps"]) == snap["env_steps"]
    assert float(first["eval_team_reward"]) == pytest.approx(m["team_reward"].mean())
    # run again: every run is reused (nothing retrained) and the comparison is the same
    models = {p: p.stat().st_mtime_ns for p in runs.rglob("*") if p.name in ("team.npz", "model.zip",
                                                                           "model.npz")}
    assert models
    assert cl.main(argv) == 0
    printed = capsys.readouterr().out
    assert "training into" not in printed and printed.count("reusing") == 2 * len(learners[2:])
    assert {p: p.stat().st_mtime_ns for p in models} == models
    again = _rows(out / "compare.csv")
    assert [r["team_reward"] for r in again] == [r["team_reward"] for r in table]


def test_interrupted_runs_resume_and_failures_name_their_log(tmp_path, capsys):
    ga, marl = cl.BY_NAME["ga"], cl.BY_NAME["mappo"]
    folder = tmp_path / "ga_s0"
    assert "--resume" not in cl.train_command(ga, 0, folder, tiny=True)
    folder.mkdir()
    np.savez(folder / "checkpoint.npz", x=np.zeros(1))
    cmd = cl.train_command(ga, 0, folder, tiny=True)
    assert cmd[cmd.index("--resume") + 1] == str(folder) and "--snapshot-every" in cmd
    assert "--seed" not in cmd  # a resumed run keeps its saved settings
    (tmp_path / "mappo_s0").mkdir()
    (tmp_path / "mappo_s0" / "checkpoint.pt").write_bytes(b"")
    assert "--resume" in cl.train_command(marl, 0, tmp_path / "mappo_s0", tiny=True)
    # a GA folder holding a stranger's file: pursuit evolve refuses it, the script says which
    runs = tmp_path / "runs"
    (runs / "ga_s0").mkdir(parents=True)
    (runs / "ga_s0" / "notes.txt").write_text("mine")
    assert cl.main(["--tiny", "--runs", str(runs), "--learners", "ga", "--seeds", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("compare_learners: error: ga seed 0 failed") and "ga_s0.log" in err
    assert "already holds files" in (runs / "logs" / "ga_s0.log").read_text()
    assert (runs / "ga_s0" / "notes.txt").read_text() == "mine"


def test_bad_flags_are_one_line_errors(tmp_path, capsys):
    assert cl.main(["--learners", "greedy,alphazero", "--runs", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "alphazero" in err and "allowed" in err and len(err.strip().splitlines()) == 1
    assert cl.main(["--learners", "greedy,greedy", "--runs", str(tmp_path)]) == 2
    with pytest.raises(SystemExit) as bad:
        cl.main(["--seeds", "0,x"])
    assert bad.value.code == 2 and "--seeds" in capsys.readouterr().err
    # a dry run prints the commands of the default budget and trains nothing
    assert cl.main(["--dry-run", "--runs", str(tmp_path / "r"), "--learners", "greedy,ga,mappo",
                    "--seeds", "0"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 2 and "evolve --snapshot-every 250 --seed 0" in printed[0]
    assert "baseline train mappo --seed 0" in printed[1]
    assert not (tmp_path / "r" / "ga_s0").exists()
