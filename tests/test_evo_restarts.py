"""Restarts: R lockstep runs in one ``evolve``, the held-out pick, restarts=1, resume, the CLI."""

import json

import numpy as np
import pytest

from evolution.network import NetworkSpec
from evolution.restarts import pick, restart_seeds
from evolution.run import evolve
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main

SMALL = dict(generations=12, checkpoint_every=4, final_episodes=3, episodes_per_generation=2,
             network=NetworkSpec(n_descriptors=30))


def cfg(**kw):
    return EvolveConfig(**{**SMALL, **kw})


def run(c, out=None, **kw):
    return evolve(c, out, progress=False, gif=False, eval_episodes=5, **kw)


def test_restart_seeds():
    assert restart_seeds(7, 1) == [7]
    s = restart_seeds(7, 4)
    assert s[0] == 7 and len(set(s)) == 4 and all(0 <= x <= 2**62 for x in s)
    assert restart_seeds(7, 2) == s[:2]  # more restarts only add runs
    assert restart_seeds(8, 2)[1] != s[1]


def test_pick_ties_to_lowest():
    assert pick(np.array([3.0, 5.0, 5.0, 1.0])) == 1
    assert pick(np.array([2.0])) == 0


@pytest.mark.parametrize("evaluation", ["class", "team"])
def test_pick_is_the_best_of_the_runs(tmp_path, evaluation):
    c = cfg(restarts=3, evaluation=evaluation)
    res = run(c, tmp_path / "r")
    rs = res.summary["restarts"]
    seeds = restart_seeds(c.seed, 3)
    assert rs["count"] == 3 and rs["seeds"] == seeds
    # Each restart is the single run of its seed; its best team's held-out score is recorded.
    scores, teams, metrics = [], [], []
    for s in seeds:
        alone = Evolution(c, [s])
        for _ in range(c.generations):
            alone.step()
        t, score = alone.best_teams(alone.final_fitness())
        scores.append(float(score[0]))
        teams.append(t[0])
        metrics.append(alone.metrics[0])
    assert rs["final_fitness"] == pytest.approx(scores, rel=0, abs=1e-9)
    assert rs["picked"] == int(np.argmax(scores))
    assert scores[rs["picked"]] == max(scores)
    saved = np.load(tmp_path / "r" / "team.npz")["genomes"]
    np.testing.assert_array_equal(saved, teams[rs["picked"]])
    pop = np.load(tmp_path / "r" / "population.npz")
    assert pop["population"].shape[0] == c.population
    # metrics: the mean over the restarts, one row per generation.
    mean = np.mean(np.stack(metrics), axis=0, dtype=np.float64).astype(np.float32)
    np.testing.assert_array_equal(res.metrics, mean)
    rows = (tmp_path / "r" / "metrics.csv").read_text().splitlines()
    assert len(rows) == c.generations + 1
    assert float(rows[-1].split(",")[1]) == pytest.approx(float(mean[-1, 0]), rel=1e-5)


def test_restarts_1_is_the_old_single_run(tmp_path):
    """restarts=1 is exactly the run ``evolve`` made before restarts existed."""
    c = cfg()
    assert c.restarts == 1
    res = run(c, tmp_path / "one")
    old = Evolution(c)  # the former path: one run of config.seed, its best team
    for _ in range(c.generations):
        old.step()
    fitness = old.final_fitness()
    np.testing.assert_array_equal(res.metrics, old.metrics[0])
    np.testing.assert_array_equal(np.load(tmp_path / "one" / "team.npz")["genomes"],
                                  old.best_team(0, fitness))
    pop = np.load(tmp_path / "one" / "population.npz")
    np.testing.assert_array_equal(pop["population"], old.state.population[0])
    np.testing.assert_array_equal(pop["fitness"], fitness[0])
    assert res.summary["restarts"] == {"count": 1, "picked": 0, "seeds": [0],
                                       "final_fitness": [float(fitness[0].max())]}
    # and a config.json without the field (written before restarts existed) loads as 1.
    d = c.to_dict()
    del d["restarts"]
    assert EvolveConfig.from_dict(d).to_dict() == c.to_dict()


def test_resume_equals_uninterrupted(tmp_path):
    c = cfg(restarts=2)
    full, part = tmp_path / "full", tmp_path / "part"
    a = run(c, full)
    run(c, part, stop_after=6)
    assert len((part / "metrics.csv").read_text().splitlines()) == 7
    b = run(c, part, resume=True)
    for f in ("metrics.csv", "config.json"):
        assert (full / f).read_text() == (part / f).read_text()
    np.testing.assert_array_equal(np.load(full / "team.npz")["genomes"],
                                  np.load(part / "team.npz")["genomes"])
    assert a.summary["restarts"] == b.summary["restarts"]
    assert a.summary["held_out"] == b.summary["held_out"]


def test_config_and_cli_bounds(tmp_path, capsys):
    for bad in (0, -1, True, 2.0):
        with pytest.raises(ValueError, match="restarts"):
            cfg(restarts=bad)
    for argv, match in ((["--restarts", "0"], "--restarts"), (["--restarts", "x"], "--restarts"),
                        (["--restarts", "1001"], "1..1000")):
        with pytest.raises(SystemExit) as e:
            main(["evolve", "--out", str(tmp_path / "x"), *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "x").exists()


def test_cli_restarts_paper_and_resume(tmp_path, capsys):
    out = tmp_path / "run"
    base = ["--generations", "4", "--no-progress", "--no-gif", "--final-episodes", "2",
            "--eval-episodes", "5", "--descriptors", "30"]
    assert main(["evolve", "--restarts", "2", "--out", str(out), *base]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["restarts"]["count"] == 2
    assert json.loads((out / "config.json").read_text())["restarts"] == 2
    capsys.readouterr()
    assert main(["evolve", "--resume", str(out), "--restarts", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--restarts" in err, err
    paper = tmp_path / "paper"
    assert main(["evolve", "--paper", "--out", str(paper), *base]) == 0
    assert json.loads((paper / "config.json").read_text())["restarts"] == 1


def test_default_recipe_restarts_and_paper_keeps_one():
    from evolution.commands import config_from_args
    from evolution.trainer import DEFAULT_RECIPE
    from pursuit.cli import build_parser

    p = build_parser()
    d = config_from_args(p.parse_args(["evolve"]))
    assert d.restarts == DEFAULT_RECIPE["restarts"] == 2
    assert d.final_episodes == DEFAULT_RECIPE["final_episodes"] == 500
    assert config_from_args(p.parse_args(["evolve", "--paper"])).restarts == 1
    assert config_from_args(p.parse_args(["evolve", "--restarts", "5"])).restarts == 5
