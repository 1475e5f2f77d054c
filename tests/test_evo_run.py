"""End to end: determinism, resume, the CLI's artifacts and its bad-input handling."""

import json
import os

import numpy as np
import pytest

from evolution.network import NetworkSpec
from evolution.run import evolve
from evolution.selection import Operators
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main

SMALL = dict(generations=40, checkpoint_every=10, final_episodes=2,
             network=NetworkSpec(n_descriptors=30))


def cfg(**kw):
    return EvolveConfig(**{**SMALL, **kw})


@pytest.mark.parametrize("method", ["total", "tournament-random", "tournament-linear",
                                    "tournament-2d"])
def test_same_seed_same_metrics(method):
    a = evolve(cfg(method=method, generations=15), progress=False, gif=False, eval_episodes=5)
    b = evolve(cfg(method=method, generations=15), progress=False, gif=False, eval_episodes=5)
    np.testing.assert_array_equal(a.metrics, b.metrics)
    c = evolve(cfg(method=method, generations=15, seed=1), progress=False, gif=False,
               eval_episodes=5)
    assert not np.array_equal(a.metrics, c.metrics)


@pytest.mark.parametrize("evaluation", ["class", "team"])
def test_lockstep_runs_equal_single_runs(evaluation):
    c = cfg(generations=12, evaluation=evaluation)
    together = Evolution(c, [3, 4, 5])
    alone = Evolution(c, [4])
    for _ in range(12):
        together.step()
        alone.step()
    np.testing.assert_array_equal(together.metrics[1], alone.metrics[0])
    np.testing.assert_array_equal(together.state.population[1], alone.state.population[0])


def test_resume_is_identical_to_uninterrupted(tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    evolve(cfg(), full, progress=False, gif=False, eval_episodes=5)
    evolve(cfg(), part, progress=False, gif=False, eval_episodes=5, stop_after=20)
    assert len((part / "metrics.csv").read_text().splitlines()) == 21
    evolve(cfg(), part, resume=True, progress=False, gif=False, eval_episodes=5)
    assert (full / "metrics.csv").read_text() == (part / "metrics.csv").read_text()
    a, b = np.load(full / "team.npz"), np.load(part / "team.npz")
    np.testing.assert_array_equal(a["genomes"], b["genomes"])


def test_cli_evolve_eval_show_network(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["evolve", "--generations", "25", "--out", str(out), "--no-progress",
               "--descriptors", "40", "--final-episodes", "2", "--eval-episodes", "10",
               "--checkpoint-every", "10", "--method", "total"])
    assert rc == 0
    for f in ("config.json", "metrics.csv", "checkpoint.npz", "population.npz", "team.npz",
              "summary.json", "reward.png", "best_episode.gif"):
        assert (out / f).stat().st_size > 0, f
    header = (out / "metrics.csv").read_text().splitlines()[0]
    assert header.startswith("generation,team_reward,captured_steps,capture_events,"
                             "best_fitness,mean_fitness")
    assert len((out / "metrics.csv").read_text().splitlines()) == 26
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "total" and saved["network"]["n_descriptors"] == 40
    capsys.readouterr()
    assert main(["eval", str(out), "--episodes", "30", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["episodes"] == 30
    for k in ("team_reward", "captured_steps", "capture_events", "captured"):
        assert res[k]["ci_low"] <= res[k]["mean"] <= res[k]["ci_high"]
    assert main(["eval", "random", "--episodes", "20"]) == 0
    assert "95% CI" in capsys.readouterr().out
    assert main(["show-network", str(out), "--robot", "3"]) == 0
    assert (out / "network_3.png").stat().st_size > 0


def test_cli_paper_preset(tmp_path):
    out = tmp_path / "paper"
    assert main(["evolve", "--paper", "--generations", "3", "--out", str(out), "--no-progress",
                 "--no-gif", "--final-episodes", "1", "--eval-episodes", "5"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["operators"] == {"crossover_rate": 0.6, "mutation_rate": 0.03,
                                  "mutation_unit": "bit", "crossover_points": "bit"}
    assert saved["network"]["ties"] == "lowest"
    assert saved["network"]["mapping"] == "ignore" and saved["network"]["bias"] is False


def one_line_error(capsys, argv, match):
    with pytest.raises(SystemExit) as e:
        rc = main(argv)
        raise SystemExit(rc)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert match in err, err


def test_bad_input_one_line_exit_2(tmp_path, capsys):
    one_line_error(capsys, ["evolve", "--method", "tournament-3d"], "tournament-3d")
    one_line_error(capsys, ["evolve", "--crossover-rate", "1.5"], "[0, 1]")
    one_line_error(capsys, ["evolve", "--mutation-rate", "-0.1"], "[0, 1]")
    one_line_error(capsys, ["evolve", "--generations", "-3", "--out", str(tmp_path / "x")],
                   "generations")
    one_line_error(capsys, ["evolve", "--grid-size", "3", "--out", str(tmp_path / "y")],
                   "grid_size")
    one_line_error(capsys, ["eval", "no-such-team"], "unknown team")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    one_line_error(capsys, ["evolve", "--out", str(blocker / "sub"), "--generations", "2"],
                   "--out")


def test_existing_output_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    one_line_error(capsys, ["evolve", "--out", str(out), "--generations", "2"], "already holds")
    assert (out / "keep.txt").read_text() == "mine"


def test_corrupt_or_mismatched_checkpoint_refused(tmp_path, capsys):
    out = tmp_path / "run"
    evolve(cfg(), out, progress=False, gif=False, eval_episodes=5, stop_after=10)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    ck = out / "checkpoint.npz"
    good = ck.read_bytes()
    ck.write_bytes(b"not a checkpoint")
    one_line_error(capsys, ["evolve", "--resume", str(out)], "corrupt")
    ck.write_bytes(good)
    conf = json.loads((out / "config.json").read_text())
    conf["seed"] = 99
    (out / "config.json").write_text(json.dumps(conf))
    one_line_error(capsys, ["evolve", "--resume", str(out)], "does not match")
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after["metrics.csv"] == before["metrics.csv"]
    assert after["checkpoint.npz"] == before["checkpoint.npz"]
    one_line_error(capsys, ["evolve", "--resume", str(tmp_path / "none")], "nothing to resume")


def test_checkpoint_write_is_atomic(tmp_path, monkeypatch):
    out = tmp_path / "run"
    evolve(cfg(), out, progress=False, gif=False, eval_episodes=5, stop_after=10)
    good = (out / "checkpoint.npz").read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    import evolution.trainer as T

    monkeypatch.setattr(T.np, "savez", boom)
    evo = Evolution(cfg())
    with pytest.raises(KeyboardInterrupt):
        evo.save_checkpoint(out / "checkpoint.npz")
    assert (out / "checkpoint.npz").read_bytes() == good
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]


def test_config_validation_names_fields():
    for kw, field in [({"method": "x"}, "method"), ({"evaluation": "solo"}, "evaluation"),
                      ({"episodes_per_generation": 0}, "episodes_per_generation"),
                      ({"population": 17, "method": "tournament-2d"}, "population"),
                      ({"env": {"grid_sise": 5}}, "grid_sise")]:
        with pytest.raises(ValueError, match=field):
            EvolveConfig(**kw)
    with pytest.raises(ValueError, match="population size == n_predators"):
        EvolveConfig(evaluation="team", population=24, method="total")
    assert Operators().mutation_rate <= 1


def test_a_short_run_learns():
    # The defaults, 400 tournaments, 3 seeds in lockstep: the last 50 generations'
    # team reward is clearly above the first 50's in every run (seen: ~10 -> ~20).
    evo = Evolution(EvolveConfig(generations=400), [0, 1, 2])
    for _ in range(400):
        evo.step()
    reward = evo.metrics[:, :, 0]
    first, last = reward[:, :50].mean(axis=1), reward[:, -50:].mean(axis=1)
    assert (last > first + 4).all(), (first, last)
    assert last.mean() > 1.6 * first.mean()


def test_example_evolve_script_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "examples" / "evolve.py"
    out = tmp_path / "ex"
    res = subprocess.run([sys.executable, str(script), "--generations", "30", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "held-out best team" in res.stdout
    assert (out / "example_curve.png").stat().st_size > 0
    assert (out / "reward.png").exists() and (out / "best_episode.gif").exists()
