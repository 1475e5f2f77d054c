"""The sweep: configurations, seeds, a tiny sweep end to end, kill and resume,
and the executors agreeing."""

import json

import numpy as np
import pytest

from evolution.experiments import chunk as chunk_mod
from evolution.experiments import configs
from evolution.experiments import sweep as sweep_mod
from evolution.experiments.configs import EXPERIMENTS, Setting, run_seed, settings_for
from evolution.experiments.sweep import Sweep, SweepSpec
from evolution.trainer import EvolveConfig
from pursuit.cli import main as pursuit
from pursuit_common import stats

TINY = dict(runs=3, generations=12, chunk_runs=2, snapshots=3, checkpoint_every=4)
PICK = ["2d_cp0.6_mp0.03", "random_cp0.6_mp0.03"]


def test_twelve_distinct_configurations_shared_ones_run_once():
    every = EXPERIMENTS["all"]
    assert len(every) == len({s.name for s in every}) == 12
    assert len(EXPERIMENTS["fig9"]) == 9 and len(EXPERIMENTS["fig10"]) == 3
    assert len(EXPERIMENTS["fig11"]) == 4 and len(EXPERIMENTS["table4"]) == 11
    shared = Setting("tournament-2d", 0.6, 0.03)
    for fig in ("fig9", "fig10", "fig11"):
        assert shared in EXPERIMENTS[fig]
    assert {s.method for s in EXPERIMENTS["fig10"]} == {"tournament-2d"}
    assert sorted(s.mp for s in EXPERIMENTS["fig9"]) == [0.0] * 3 + [0.03] * 3 + [0.07] * 3
    with pytest.raises(ValueError, match="unknown configuration"):
        settings_for("fig10", ["total_cp0.6_mp0.03"])


def test_configurations_keep_the_project_defaults():
    base = EvolveConfig()
    cfg = Setting("tournament-linear", 0.3, 0.07).evolve_config(base, 99)
    assert cfg.network == base.network and cfg.evaluation == base.evaluation
    assert cfg.operators.mutation_unit == base.operators.mutation_unit
    assert (cfg.method, cfg.operators.crossover_rate, cfg.operators.mutation_rate,
            cfg.generations) == ("tournament-linear", 0.3, 0.07, 99)


def test_run_seeds_are_stable_and_distinct():
    # A fixed value: the hash must never change between versions or processes.
    assert run_seed(0, "2d_cp0.6_mp0.03", 0) == run_seed(0, "2d_cp0.6_mp0.03", 0)
    assert run_seed(0, "2d_cp0.6_mp0.03", 0) == 2386318773490709059
    seeds = {run_seed(s, c.name, i) for s in (0, 1) for c in configs.EXPERIMENTS["all"]
             for i in range(50)}
    assert len(seeds) == 2 * 12 * 50
    assert all(0 <= s < 2**63 for s in seeds)


def _chunks(out):
    files = sorted((out / "chunks").rglob("*.npz"))
    data = {}
    for f in files:
        with np.load(f) as z:
            data[str(f.relative_to(out))] = {k: z[k] for k in z.files
                                             if k not in ("wall_s", "pid")}
    return data


def _assert_same(a, b):
    assert a.keys() == b.keys() and a
    for k in a:
        assert a[k].keys() == b[k].keys()
        for f in a[k]:
            np.testing.assert_array_equal(a[k][f], b[k][f], err_msg=f"{k}:{f}")


def test_tiny_sweep_end_to_end_writes_every_file(tmp_path):
    out = tmp_path / "sweep"
    rc = pursuit(["experiment", "all", "--runs", "2", "--generations", "12", "--out", str(out),
                  "--workers", "1", "--configs", "2d_cp0.6_mp0.03,random_cp0.6_mp0.03,"
                  "2d_cp0.3_mp0.03,total_cp0.6_mp0.03", "--snapshots", "2",
                  "--phase-episodes", "3", "--robust-episodes", "4", "--no-progress",
                  "--checkpoint-every", "5"])
    assert rc == 0
    for f in ("sweep.json", "timing.json", "runs.npz", "curves.csv", "fig9.png", "fig10.png",
              "fig11.png", "table4.md", "table4.csv", "phases.csv", "phases.png",
              "robustness.csv", "robustness.png", "summary.json"):
        assert (out / f).exists() and (out / f).stat().st_size > 0, f
    assert len(list((out / "chunks").rglob("*.npz"))) == 4
    assert not list((out / "checkpoints").glob("*.npz"))  # cleaned up when done
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["configurations"]) == {"2d_cp0.6_mp0.03", "random_cp0.6_mp0.03",
                                              "2d_cp0.3_mp0.03", "total_cp0.6_mp0.03"}
    md = (out / "table4.md").read_text()
    assert "| 2-D area (2D-AVR) |" in md and "| 48" in md and "Mann-Whitney" in md
    with np.load(out / "runs.npz") as z:
        assert z["2d_cp0.6_mp0.03/blocks"].shape[:1] == (2,)
    # the phase file has one row per snapshot (generation 0, 6, 12) per configuration
    assert len((out / "phases.csv").read_text().strip().splitlines()) == 1 + 4 * 3
    # robustness: k = 0..5 for 4 configurations plus the hand-made reference
    assert len((out / "robustness.csv").read_text().strip().splitlines()) == 1 + 5 * 6
    # Started again: nothing to redo, same chunks, different settings are refused.
    before = _chunks(out)
    assert pursuit(["experiment", "all", "--runs", "2", "--generations", "12", "--out", str(out),
                    "--configs", "2d_cp0.6_mp0.03", "--snapshots", "2", "--no-progress",
                    "--checkpoint-every", "5", "--no-analysis"]) == 0
    _assert_same(before, _chunks(out))
    assert pursuit(["experiment", "all", "--runs", "3", "--generations", "12", "--out", str(out),
                    "--no-progress", "--no-analysis"]) == 2


class Killed(Exception):
    pass


def test_killed_sweep_resumes_without_redoing_finished_runs(tmp_path, monkeypatch):
    spec = SweepSpec(**TINY)
    settings = [s for s in EXPERIMENTS["all"] if s.name in PICK]
    ref = Sweep(tmp_path / "ref", spec, settings)
    ref.run(progress=False)

    # Kill the sweep part-way through its third chunk (after 2 chunks are done).
    done_gens = {"n": 0}
    real_update = sweep_mod._Bar.update

    def dying_update(self, n):
        done_gens["n"] += n
        real_update(self, n)
        if done_gens["n"] >= 2 * 12 + 12 + 2 * 9:  # 2 chunks + 9 generations of 2 runs
            raise Killed

    monkeypatch.setattr(sweep_mod._Bar, "update", dying_update)
    monkeypatch.setattr(chunk_mod, "REPORT_EVERY_S", 0.0)  # report every generation
    killed = Sweep(tmp_path / "killed", spec, settings)
    with pytest.raises(Killed):
        killed.run(progress=True)
    monkeypatch.setattr(sweep_mod._Bar, "update", real_update)
    finished = sorted((tmp_path / "killed" / "chunks").rglob("*.npz"))
    assert len(finished) == 2
    ckpt = list((tmp_path / "killed" / "checkpoints").glob("*.ckpt.npz"))
    assert len(ckpt) == 1
    with np.load(ckpt[0]) as z:
        assert int(z["generation"]) == 8  # the last checkpoint before the kill
    mtimes = {f: f.stat().st_mtime_ns for f in finished}

    ran = []
    real_run_chunk = sweep_mod.executors.run_chunk

    def counting(task, progress=None):
        ran.append(task.key)
        return real_run_chunk(task, progress)

    monkeypatch.setattr(sweep_mod.executors, "run_chunk", counting)
    restarted = Sweep(tmp_path / "killed", spec, settings)
    restarted.run(progress=False)
    assert len(ran) == 2  # the interrupted chunk and the one never started
    assert {f: f.stat().st_mtime_ns for f in finished} == mtimes
    _assert_same(_chunks(tmp_path / "ref"), _chunks(tmp_path / "killed"))


def test_local_pool_and_lockstep_agree_with_single_runs(tmp_path):
    settings = [s for s in EXPERIMENTS["all"] if s.name == PICK[0]]
    a = Sweep(tmp_path / "a", SweepSpec(**{**TINY, "chunk_runs": 3}), settings)
    a.run(progress=False)
    b = Sweep(tmp_path / "b", SweepSpec(**{**TINY, "chunk_runs": 1}), settings)
    b.run(workers=2, progress=False)
    da, db = a.load(settings[0]), b.load(settings[0])
    for k in ("run_seeds", "metrics", "best_team", "best_fitness", "snap_teams", "snap_fitness"):
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)


@pytest.mark.slow
@pytest.mark.ray
def test_ray_executor_matches_local(tmp_path):
    ray = pytest.importorskip("ray")
    spec = SweepSpec(**TINY)
    settings = [s for s in EXPERIMENTS["all"] if s.name in PICK]
    Sweep(tmp_path / "local", spec, settings).run(progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        Sweep(tmp_path / "ray", spec, settings).run(executor="ray", workers=2, progress=True)
    finally:
        ray.shutdown()
    _assert_same(_chunks(tmp_path / "local"), _chunks(tmp_path / "ray"))


def test_statistics_match_scipy():
    sp = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    a = rng.normal(30, 5, 50).round()
    b = rng.normal(32, 5, 50).round()
    c = rng.normal(31, 5, 40).round()
    u, p = stats.mann_whitney(a, b)
    ref = sp.mannwhitneyu(a, b, alternative="two-sided", method="asymptotic")
    assert u == pytest.approx(ref.statistic) and p == pytest.approx(ref.pvalue, rel=1e-6)
    h, p = stats.kruskal(a, b, c)
    ref = sp.kruskal(a, b, c)
    assert h == pytest.approx(ref.statistic) and p == pytest.approx(ref.pvalue, rel=1e-6)
    for df in (1, 4, 49):
        assert stats.t_quantile(0.975, df) == pytest.approx(sp.t.ppf(0.975, df), rel=1e-7)
    m, lo, hi = stats.mean_ci(a)
    ref = sp.t.interval(0.95, len(a) - 1, loc=a.mean(), scale=sp.sem(a))
    assert (lo, hi) == pytest.approx(ref)
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_bad_arguments_are_user_errors(tmp_path):
    with pytest.raises(SystemExit) as exc:  # argparse: one line, exit code 2
        pursuit(["experiment", "fig9", "--out", str(tmp_path / "x"), "--runs", "0"])
    assert exc.value.code == 2
    assert pursuit(["experiment", "fig9", "--out", str(tmp_path / "x"), "--configs", "nope"]) == 2
    assert pursuit(["experiment", "fig9", "--out", str(tmp_path / "x"), "--ray-address",
                    "auto", "--runs", "1", "--generations", "1", "--no-progress"]) == 2


def test_an_unreachable_ray_address_fails_fast_with_a_clear_error(tmp_path, capsys):
    import socket

    from evolution.experiments.executors import check_ray_address

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Our own check answers (not Ray's connection retries): its message says so, no clock.
    with pytest.raises(ValueError, match=f"no Ray cluster answers at 127.0.0.1:{port}"):
        check_ray_address(f"127.0.0.1:{port}")
    check_ray_address("auto")  # left to Ray
    pytest.importorskip("ray")
    assert pursuit(["experiment", "fig9", "--out", str(tmp_path / "x"), "--executor", "ray",
                    "--ray-address", f"127.0.0.1:{port}", "--runs", "1", "--generations", "1",
                    "--no-progress"]) == 2
    assert "no Ray cluster answers" in capsys.readouterr().err


def test_slow_total_competition_chunks_are_started_first(tmp_path, monkeypatch):
    # Longest first: a total-competition chunk left for last would run alone
    # while the other workers idle. Within a cost class the grid order is kept.
    settings = [s for s in EXPERIMENTS["all"]
                if s.name in ("2d_cp0.6_mp0.03", "total_cp0.6_mp0.03", "random_cp0.6_mp0.03")]
    order = []

    def record(tasks, on_done, executor, workers, progress, address):
        order.extend(t.key for t in tasks)

    monkeypatch.setattr(sweep_mod.executors, "run", record)
    sw = Sweep(tmp_path / "s", SweepSpec(**TINY), settings)
    sw.run(progress=False)
    grid = [t.key for t in sw.tasks()]
    assert sorted(order) == sorted(grid)
    assert [k.split("/")[0] for k in order] == (["total_cp0.6_mp0.03"] * 2
                                                + ["2d_cp0.6_mp0.03"] * 2
                                                + ["random_cp0.6_mp0.03"] * 2)
