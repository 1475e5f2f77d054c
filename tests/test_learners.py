"""``pursuit experiment learners``: the aggregates on hand-made scores, the catalog and the
command's errors, a sweep of the scripted teams, and (slow) the tiny sweep end to end, its
resumption after an interruption and its Ray executor."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from pursuit.cli import main as pursuit_main
from pursuit.learners import aggregate
from pursuit.learners.catalog import BY_NAME, learner, train_command
from pursuit.learners.cli import main, plan_of
from pursuit.learners.sweep import RUN_COLUMNS, LearnerSweep, SweepStopped

pytest.importorskip("rliable")


def _has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# -- the aggregates on hand-made scores ------------------------------------------------------
def test_iqm_is_the_mean_of_the_middle_half():
    assert aggregate.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # the outer quarters do not move it: 3..6 stay the middle half
    assert aggregate.iqm([-1000, 0, 3, 4, 5, 6, 50, 9000]) == pytest.approx(4.5)


def test_interval_estimates_contain_the_point_and_repeat_with_the_seed():
    rng = np.random.default_rng(3)
    scores = {"a": rng.normal(50, 5, 10), "b": np.full(4, 7.0), "one": np.array([3.0])}
    est = aggregate.interval_estimates(scores, reps=500, seed=1)
    for k, e in est.items():
        assert e["runs"] == len(scores[k])
        assert e["iqm_ci_low"] <= e["iqm"] <= e["iqm_ci_high"]
        assert e["mean_ci_low"] <= e["mean"] <= e["mean_ci_high"]
        assert e["mean"] == pytest.approx(np.mean(scores[k]))
    assert est["b"]["iqm_ci_low"] == est["b"]["iqm_ci_high"] == 7.0  # constant runs: no width
    assert est["one"]["mean_ci_low"] == est["one"]["mean_ci_high"] == 3.0
    assert aggregate.interval_estimates(scores, reps=500, seed=1) == est


def test_probability_of_improvement_of_separated_equal_and_mixed_samples():
    hi, lo = np.array([10.0, 11, 12, 13]), np.array([1.0, 2, 3])
    p = aggregate.probability_of_improvement(hi, lo, reps=300)
    assert p["p"] == 1.0 and p["ci_low"] == p["ci_high"] == 1.0
    assert aggregate.probability_of_improvement(lo, hi, reps=300)["p"] == 0.0
    assert aggregate.probability_of_improvement(hi, hi, reps=300)["p"] == 0.5
    # 2 of the 4 pairs have x > y, one ties (counts half): (2 + 0.5) / 4
    mixed = aggregate.probability_of_improvement(np.array([1.0, 3]), np.array([1.0, 2]), reps=300)
    assert mixed["p"] == pytest.approx(0.625)
    assert 0.0 <= mixed["ci_low"] <= mixed["p"] <= mixed["ci_high"] <= 1.0


def test_curve_band_is_the_iqm_over_runs_on_the_shared_range():
    x = np.array([10.0, 100.0, 1000.0])
    same = aggregate.curve_band([(x, np.array([1.0, 2, 3]))] * 3, reps=200)
    assert same is not None
    grid, mid, lo, hi = same
    assert grid[0] == 10.0 and grid[-1] == pytest.approx(1000.0)
    np.testing.assert_allclose(mid, np.interp(grid, x, [1.0, 2, 3]))
    np.testing.assert_allclose(lo, mid)
    np.testing.assert_allclose(hi, mid)
    # a run from 100 on: the grid starts where every run has points
    other = aggregate.curve_band([(x, np.zeros(3)), (np.array([100.0, 5000]), np.ones(2))], reps=200)
    assert other is not None and other[0][0] == 100.0 and other[0][-1] == pytest.approx(1000.0)
    assert aggregate.curve_band([(np.array([1.0, 2]), np.zeros(2)),
                                 (np.array([5.0, 6]), np.zeros(2))], reps=200) is None


# -- the catalog and the command line --------------------------------------------------------
def test_catalog_seeds_and_marl_by_name(tmp_path):
    assert [BY_NAME[n].seeds for n in ("ga", "mappo", "ippo")] == [10, 10, 10]
    assert all(BY_NAME[n].seeds >= 5 for n in ("qmix", "ppo", "ppo_scratch", "dqn", "cmaes",
                                                "map_elites"))
    assert BY_NAME["rllib_ppo"].seeds >= 3
    vdn = learner("marl:vdn")
    assert (vdn.name, vdn.kind, vdn.args) == ("marl_vdn", "marl", ("vdn",))
    cmd = train_command(vdn, 3, tmp_path / "r", tiny=False)
    assert cmd[cmd.index("train") + 1] == "vdn" and cmd[cmd.index("--seed") + 1] == "3"
    plan = plan_of(["greedy", "ga", "mappo"], None, tiny=False)
    assert [(w.name, s) for w, s in plan] == [("greedy", 0)] + [("ga", s) for s in range(10)] + [
        ("mappo", s) for s in range(10)]
    assert [(w.name, s) for w, s in plan_of(["ga"], [4, 7], tiny=True)] == [("ga", 4), ("ga", 7)]


@pytest.mark.parametrize("argv, needle", [
    (["--out", "X", "--learners", "ga,nope"], "unknown learner 'nope'"),
    (["--out", "X", "--learners", "ga,ga"], "named twice"),
    (["--learners", "ga"], "--out DIR is required"),
    (["--out", "X", "--seeds", "3,x"], "expected seeds like"),
    (["--out", "X", "--executor", "mpi"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(argv, needle, capsys, tmp_path):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    try:
        rc = pursuit_main(["experiment", "learners", *argv])
    except SystemExit as exc:  # argparse's own checks exit from the parser
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_flags_before_the_name_get_a_pointer_and_list_and_dry_run(capsys, tmp_path):
    assert pursuit_main(["experiment", "--out", str(tmp_path), "learners"]) == 2
    assert "give them after its name" in capsys.readouterr().err
    assert main(["--list"]) == 0
    assert "rllib_ppo" in capsys.readouterr().out
    assert main(["--out", str(tmp_path / "d"), "--learners", "greedy,ga", "--seeds", "0,1",
                 "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("greedy_s0 [todo]: (scripted: greedy)")
    assert [line.split()[0] for line in out] == ["greedy_s0", "ga_s0", "ga_s1"]
    assert "pursuit evolve" in out[1] and "--seed 1" in out[2]
    assert not (tmp_path / "d" / "runs").exists()


def test_scripted_sweep_writes_tables_and_aggregates(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["--out", str(out), "--learners", "random,greedy,distributed", "--episodes", "30",
            "--reps", "100"]
    assert main(argv) == 0
    runs = _rows(out / "runs.csv")
    assert tuple(runs[0]) == RUN_COLUMNS
    assert [r["learner"] for r in runs] == ["random", "greedy", "distributed"]
    from pursuit.teams import resolve
    from pursuit_env.config import PursuitConfig
    from pursuit_env.evaluate import run_episodes

    team = resolve("greedy", PursuitConfig(), seed=777)  # pursuit eval's protocol
    want = run_episodes(team.policy, team.config, 30, seed=777)
    assert float(runs[1]["team_reward"]) == pytest.approx(want["team_reward"].mean())
    assert float(runs[1]["capture_rate"]) == pytest.approx(want["captured"].mean())
    with np.load(out / "results" / "greedy_s0.npz") as z:
        np.testing.assert_array_equal(z["team_reward"], want["team_reward"])
    agg = {r["learner"]: r for r in _rows(out / "aggregates.csv")}
    assert float(agg["greedy"]["team_reward_iqm"]) == pytest.approx(want["team_reward"].mean())
    assert "| greedy | 1 |" in (out / "aggregates.md").read_text()
    for png in ("performance_profiles.png", "sample_efficiency.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    # again: nothing is run, the same tables come out
    first = (out / "runs.csv").read_text()
    capsys.readouterr()
    assert main(argv) == 0
    assert "3 tasks (0 run now)" in capsys.readouterr().err
    assert (out / "runs.csv").read_text() == first


def test_report_aggregates_the_finished_runs_and_runs_nothing(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["--out", str(out), "--learners", "greedy", "--episodes", "20", "--reps", "50"]) == 0
    capsys.readouterr()
    # random and ga_s0 are not finished: the report runs neither and tables greedy alone
    assert main(["--out", str(out), "--learners", "random,greedy,ga", "--seeds", "0",
                 "--episodes", "20", "--reps", "50", "--report"]) == 0
    assert "3 tasks (1 finished, none run now)" in capsys.readouterr().err
    assert [r["learner"] for r in _rows(out / "runs.csv")] == ["greedy"]
    assert sorted(p.name for p in (out / "results").glob("*.json")) == ["greedy_s0.json"]
    assert not (out / "runs" / "ga_s0").exists()
    assert main(["--out", str(tmp_path / "none"), "--report"]) == 2
    assert "no sweep folder" in capsys.readouterr().err
    assert main(["--out", str(out), "--learners", "random", "--report"]) == 2
    assert "none of the plan's runs is finished" in capsys.readouterr().err
    assert main(["--out", str(out), "--report", "--no-analysis"]) == 2


def test_each_run_records_its_ring_roles_and_the_report_fills_older_records(tmp_path, capsys):
    from pursuit.teams import resolve
    from pursuit_env.config import PursuitConfig
    from pursuit_env.ring import ring_roles

    out = tmp_path / "g"
    argv = ["--out", str(out), "--learners", "greedy,distributed_nearest", "--episodes", "40", "--reps", "50"]
    assert main(argv) == 0
    team = resolve("distributed:nearest", PursuitConfig(), seed=777)
    want = ring_roles(team.policy, team.config, 40, seed=777)
    rec = json.loads((out / "results" / "distributed_nearest_s0.json").read_text())["record"]
    assert want["ring_robot_steps"] > 0  # the nearest-first rule holds rings
    assert rec["ring_robot_steps"] == want["ring_robot_steps"]
    assert rec["ring_eat"] == pytest.approx(want["eat"])
    assert rec["ring_non_eating"] == pytest.approx(want["pushers_per_ring"])
    assert rec["ring_eat_reward_lost"] == pytest.approx(want["eat_reward_lost"])
    rings = {r["learner"]: r for r in _rows(out / "rings.csv")}
    assert rings["distributed (nearest first)"]["runs_counted"] == "1"
    assert float(rings["distributed (nearest first)"]["eat_min"]) == pytest.approx(want["eat"])
    assert "| distributed (nearest first) | 1 of 1 | 1 |" in (out / "rings.md").read_text()
    assert rings["greedy"]["runs_counted"] == "1"
    # a record made before the count: the report counts it again from the team ...
    path = out / "results" / "distributed_nearest_s0.json"
    saved = json.loads(path.read_text())
    for k in list(saved["record"]):
        if k.startswith("ring_"):
            del saved["record"][k]
    path.write_text(json.dumps(saved))
    capsys.readouterr()
    assert main([*argv, "--report"]) == 0
    assert "distributed_nearest_s0: rings counted" in capsys.readouterr().err
    again = json.loads(path.read_text())["record"]
    assert again["ring_robot_steps"] == rec["ring_robot_steps"] and again["ring_eat"] == rec["ring_eat"]
    # ... but not when the team there scores other than the record (another team)
    for k in list(saved["record"]):
        if k.startswith("ring_"):
            del saved["record"][k]
    saved["record"]["team_reward"] += 1.0
    path.write_text(json.dumps(saved))
    assert main([*argv, "--report"]) == 0
    assert "holds another team" in capsys.readouterr().err
    assert "ring_eat" not in json.loads(path.read_text())["record"]
    assert "| distributed (nearest first) | 0 of 1 | 0 |" in (out / "rings.md").read_text()


# -- the tiny sweep (trains) ------------------------------------------------------------------
@pytest.mark.slow
def test_tiny_sweep_end_to_end(tmp_path):
    learners = ["random", "greedy", "ga"] + (["mappo"] if _has("benchmarl") else []) + (
        ["ppo"] if _has("stable_baselines3") else [])
    out = tmp_path / "t"
    assert main(["--tiny", "--out", str(out), "--learners", ",".join(learners)]) == 0
    runs = _rows(out / "runs.csv")
    trained = [n for n in learners if BY_NAME[n].trained]
    assert [(r["learner"], r["seed"]) for r in runs] == [("random", "0"), ("greedy", "0")] + [
        (n, str(s)) for n in trained for s in (0, 1)]
    for r in runs:
        assert int(r["episodes"]) == 20 and r["numba_threads"] == r["torch_threads"] == "1"
        assert float(r["team_reward_ci_low"]) <= float(r["team_reward"]) <= float(r["team_reward_ci_high"])
        assert r["load_start"] != "" and r["load_end"] != ""
        if r["learner"] in ("random", "greedy"):
            assert r["env_steps"] == r["cpu_seconds"] == ""
            continue
        assert int(r["agent_steps"]) == 20 * int(r["env_steps"]) > 0
        assert float(r["cpu_seconds"]) > 0 and float(r["train_cpu_seconds"]) > 0
        if r["learner"] == "ga":
            assert int(r["evaluations"]) == int(r["env_steps"]) // 20 > 0  # 20-step episodes
        else:
            assert int(r["gradient_updates"]) > 0
    points = _rows(out / "curves.csv")
    for n in trained:
        for s in ("0", "1"):
            mine = [p for p in points if p["learner"] == BY_NAME[n].label and p["seed"] == s]
            steps = [int(p["env_steps"]) for p in mine]
            assert len(mine) >= 2 and steps == sorted(steps)
    text = (out / "aggregates.md").read_text()
    assert "IQM" in text and ("| GA default | MAPPO | capture rate |" in text or "mappo" not in learners)
    assert {r["x_axis"] for r in _rows(out / "sample_efficiency.csv")} == {"env_steps", "cpu_seconds"}
    # every run counted its rings on its held-out episodes
    assert all(r["ring_robot_steps"] != "" and r["ring_eat_reward_lost"] != "" for r in runs)
    assert [r["learner"] for r in _rows(out / "rings.csv")] == [BY_NAME[n].label for n in learners]


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path):
    plan = plan_of(["greedy", "ga"], [0, 1], tiny=True)
    sweep = LearnerSweep(tmp_path / "k", plan, tiny=True, episodes=10, curve_episodes=4)
    with pytest.raises(SweepStopped):
        sweep.run(stop_after=2)  # killed after greedy and GA seed 0 were written
    done = {k: (tmp_path / "k" / "results" / f"{k}.json").read_bytes() for k in ("greedy_s0", "ga_s0")}
    assert not (tmp_path / "k" / "results" / "ga_s1.json").exists()
    facts = sweep.run()
    assert facts["ran"] == ["ga_s1"] and facts["tasks_run"] == 1
    for k, before in done.items():  # the finished records are untouched
        assert (tmp_path / "k" / "results" / f"{k}.json").read_bytes() == before
    log = (tmp_path / "k" / "logs" / "ga_s0.log").read_text()
    assert log.count("$ ") == 1  # GA seed 0 trained once
    assert sweep.run()["tasks_run"] == 0
    # another budget is another task: its record is redone, not reused
    other = LearnerSweep(tmp_path / "k", plan, tiny=True, episodes=12, curve_episodes=4)
    assert not any(other.is_done(t) for t in other.tasks())
    assert json.loads((tmp_path / "k" / "results" / "ga_s1.json").read_text())["record"]["episodes"] == 10


@pytest.mark.slow
@pytest.mark.ray
def test_ray_executor_gives_the_local_table(tmp_path):
    ray = pytest.importorskip("ray")
    cols = ("learner", "seed", "team_reward", "capture_rate", "env_steps", "agent_steps", "evaluations")
    argv = ["--tiny", "--learners", "greedy,ga", "--no-analysis"]
    tables = {}
    for name, extra in (("local", ["--workers", "2"]), ("ray", ["--executor", "ray"])):
        out = tmp_path / name
        if name == "ray":
            ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
        try:
            assert main([*argv, "--out", str(out), *extra]) == 0
        finally:
            if name == "ray":
                ray.shutdown()
        sweep = LearnerSweep(out, plan_of(["greedy", "ga"], None, tiny=True), tiny=True, episodes=20,
                             curve_episodes=8)
        rows = sweep.write_tables(sweep.load())
        tables[name] = [{k: r[k] for k in cols} for r in rows]
    assert len(tables["local"]) == 3 and tables["ray"] == tables["local"]


_KILLED_SWEEP = r"""
import os, signal, sys
from pursuit.learners import sweep as sweep_mod
from pursuit.learners.cli import plan_of

real, written = sweep_mod.atomic_write_text, []

def write_then_die(path, text):
    real(path, text)
    written.append(path)
    if len(written) == 2:  # SIGKILL right after the second record: no cleanup code runs
        os.kill(os.getpid(), signal.SIGKILL)

sweep_mod.atomic_write_text = write_then_die
plan = plan_of(["greedy", "ga"], [0, 1], tiny=True)
sweep_mod.LearnerSweep(sys.argv[1], plan, tiny=True, episodes=10, curve_episodes=4).run()
"""


@pytest.mark.slow
def test_a_sigkilled_sweep_resumes_without_redoing_finished_runs(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    res = subprocess.run([sys.executable, "-c", _KILLED_SWEEP, str(tmp_path / "k")], env=env,
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == -signal.SIGKILL, res.stderr[-2000:]
    results = tmp_path / "k" / "results"
    assert sorted(p.name for p in results.glob("*.json")) == ["ga_s0.json", "greedy_s0.json"]
    before = {p.name: p.read_bytes() for p in results.glob("*.json")}
    sweep = LearnerSweep(tmp_path / "k", plan_of(["greedy", "ga"], [0, 1], tiny=True), tiny=True,
                         episodes=10, curve_episodes=4)
    assert sweep.run()["ran"] == ["ga_s1"]
    assert {p: (results / p).read_bytes() for p in before} == before
    assert (tmp_path / "k" / "logs" / "ga_s0.log").read_text().count("$ ") == 1


def test_a_user_folder_or_another_programs_is_refused_untouched(tmp_path, capsys):
    """``--out`` over files the sweep did not write (a user's runs.csv, a GA run folder) is
    one line, exit code 2, and the folder's bytes stay as they were."""
    user = tmp_path / "user"
    user.mkdir()
    (user / "runs.csv").write_text("mine\n")
    ga = tmp_path / "ga"
    ga.mkdir()
    (ga / "config.json").write_text("{}")
    (ga / "metrics.csv").write_text("generation\n")
    for folder in (user, ga):
        before = {p.name: p.read_bytes() for p in folder.iterdir()}
        assert main(["--out", str(folder), "--learners", "random", "--episodes", "4"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and str(folder) in err
        assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


@pytest.mark.slow
def test_bench_learners_prints_the_cost_table_and_reports_without_training(tmp_path, capsys):
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_learners.py"
    spec = importlib.util.spec_from_file_location("bench_learners", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    argv = ["--learners", "ga", "--tiny", "--out", str(tmp_path / "b"), "--episodes", "10"]
    assert bench.main(argv) == 0
    first = capsys.readouterr().out
    row = next(line for line in first.splitlines() if line.startswith("| GA default |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[1]) > 0 and cells[5] == "1, 1" and int(cells[6].replace(",", "")) > 0
    mtime = (tmp_path / "b" / "results" / "ga_s0.json").stat().st_mtime_ns
    assert bench.main([*argv, "--report"]) == 0
    assert capsys.readouterr().out == first
    assert (tmp_path / "b" / "results" / "ga_s0.json").stat().st_mtime_ns == mtime
    assert bench.main(["--report"]) == 2
