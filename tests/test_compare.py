"""``pursuit compare`` and :func:`baselines.compare.compare` on tiny inputs."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from baselines import compare as cmp
from baselines import scripted
from pursuit import teams as registry
from pursuit.cli import main as pursuit
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import run_episodes, summarize

METRIC_KEYS = ("team_reward", "captured_steps", "capture_events", "capture_rate")


def test_compare_writes_table_csv_and_plot(tmp_path):
    cfg = PursuitConfig()
    teams = {n: scripted.make_team(n, cfg) for n in ("random", "greedy")}
    rows = cmp.compare(teams, cfg, episodes=30, seed=9, out_dir=tmp_path / "c",
                       costs={"greedy": {"env_steps": 1234, "wall_seconds": 5.5,
                                         "cpu_seconds": 9876.4}})
    assert [r["team"] for r in rows] == ["random", "greedy"]
    for f in ("compare.md", "compare.csv", "compare.png"):
        assert (tmp_path / "c" / f).stat().st_size > 0
    assert (tmp_path / "c" / "compare.png").read_bytes()[:4] == b"\x89PNG"
    # the rows agree with evaluating the team directly on the same seeds
    direct = summarize(run_episodes(scripted.make_team("greedy", cfg), cfg, 30, seed=9))
    assert rows[1]["team_reward"] == pytest.approx(direct["team_reward"]["mean"])
    assert rows[1]["capture_rate"] == pytest.approx(direct["captured"]["mean"])
    for r in rows:
        for k in METRIC_KEYS:
            assert r[f"{k}_ci_low"] <= r[k] <= r[f"{k}_ci_high"]
    assert rows[0]["env_steps"] is None and rows[1]["env_steps"] == 1234
    with open(tmp_path / "c" / "compare.csv") as f:
        table = list(csv.DictReader(f))
    assert [t["team"] for t in table] == ["random", "greedy"]
    assert float(table[1]["team_reward"]) == pytest.approx(rows[1]["team_reward"])
    assert table[0]["env_steps"] == "" and table[1]["env_steps"] == "1234"
    assert table[0]["cpu_seconds"] == "" and float(table[1]["cpu_seconds"]) == 9876.4
    md = (tmp_path / "c" / "compare.md").read_text()
    assert "| team | team reward |" in md and "| greedy |" in md and "1,234" in md
    assert "| training wall s | training CPU s |" in md
    greedy_row = next(line for line in md.splitlines() if line.startswith("| greedy |"))
    assert greedy_row.endswith("| 1,234 | - | 5.5 | 9,876 |")  # env, agent-steps, wall, CPU
    assert next(line for line in md.splitlines() if line.startswith("| random |")).endswith(
        "| - | - | - | - |")
    with pytest.raises(ValueError, match="at least one team"):
        cmp.compare({}, cfg, 5, 0, tmp_path / "d")


def test_resolve_teams_labels_and_errors():
    cfg = PursuitConfig()
    teams, costs = registry.resolve_teams(["random", "best=distributed:nearest", "random"], cfg)
    assert list(teams) == ["random", "best", "random #2"] and costs == {}
    with pytest.raises(ValueError, match="nope"):
        registry.resolve("nope", cfg)


def test_cli_compare_scripted(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", "--teams", "random,greedy,distributed", "--episodes", "20", "--seed", "3",
            "--out", str(out)]
    assert pursuit(args) == 0
    printed = capsys.readouterr().out
    assert "| distributed |" in printed and "wrote" in printed
    assert all((out / f).exists() for f in ("compare.md", "compare.csv", "compare.png"))
    assert pursuit(args) == 2  # nothing overwritten without --force
    assert "--force" in capsys.readouterr().err
    assert pursuit(args + ["--force"]) == 0
    capsys.readouterr()
    assert pursuit(["compare", "--teams", "random,nope", "--episodes", "5",
                    "--out", str(tmp_path / "x")]) == 2
    assert "nope" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_cli_compare_with_a_saved_model(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from baselines import sb3_agents

    sb3_agents.train("ppo", 400, seed=1, out=tmp_path / "ppo", progress=False, tensorboard=False,
                     n_worlds=1, n_steps=20, batch_size=100, n_epochs=1)
    out = tmp_path / "cmp"
    assert pursuit(["compare", "--teams", f"greedy,{tmp_path / 'ppo' / 'model.zip'}",
                    "--episodes", "10", "--out", str(out)]) == 0
    with open(out / "compare.csv") as f:
        table = list(csv.DictReader(f))
    assert [t["team"] for t in table] == ["greedy", "PPO"]
    assert int(table[1]["agent_steps"]) >= 400 and int(table[1]["env_steps"]) >= 20
    assert float(table[1]["wall_seconds"]) > 0
    assert float(table[1]["cpu_seconds"]) > 0  # from the sidecar
    assert np.isfinite(float(table[1]["team_reward"]))


def test_compare_resolves_an_evolved_run_folder(tmp_path):
    teams_mod = pytest.importorskip("evolution.teams")
    from evolution.network import NetworkSpec

    cfg = PursuitConfig()
    spec = NetworkSpec()
    genomes = np.random.default_rng(0).integers(0, 2, (1, 20 * spec.n_descriptors), dtype=np.uint8)
    run = tmp_path / "evo_total"
    run.mkdir()
    teams_mod.EvolvedTeam(genomes, spec, cfg).save(run / "team.npz")
    (run / "summary.json").write_text('{"generations": 10, "wall_seconds_this_session": 2.5}')  # no CPU
    (run / "config.json").write_text(
        '{"method": "total", "generations": 10, "population": 20, "evaluation": "class", '
        '"episodes_per_generation": 1, "final_episodes": 50, '
        '"env": {"max_cycles": 20, "n_predators": 20}}')
    team = registry.resolve(str(run), cfg)
    label, policy, cost = team.label, team.policy, team.cost
    assert label == "evolved:evo_total"
    # 10 generations x 20 classes x 1 episode + 20 x 50 final episodes, 20 steps each
    assert cost == {"env_steps": (10 * 20 + 20 * 50) * 20, "agent_steps": (10 * 20 + 20 * 50) * 400,
                    "wall_seconds": 2.5}
    rows = cmp.compare({label: policy}, cfg, 8, 0, tmp_path / "c", {label: cost})
    assert rows[0]["env_steps"] == 24_000 and rows[0]["cpu_seconds"] is None
    (run / "summary.json").write_text('{"env_steps": 10, "agent_steps": 200, "wall_seconds": 2.5, '
                                      '"cpu_seconds": 4.75}')
    assert registry.resolve(str(run), cfg).cost == {"env_steps": 10, "agent_steps": 200,
                                                    "wall_seconds": 2.5, "cpu_seconds": 4.75}
    # a run of 3 restarts: its team cost every restart's play (older folders: x the count)
    (run / "summary.json").write_text('{"env_steps": 10, "agent_steps": 200, "wall_seconds": 2.5, '
                                      '"restarts": {"count": 3}}')
    assert registry.resolve(str(run), cfg).cost == {"env_steps": 30, "agent_steps": 600,
                                                    "wall_seconds": 2.5}
    (run / "summary.json").write_text('{"env_steps": 10, "agent_steps": 200, "restarts": {"count": 3}, '
                                      '"env_steps_all_restarts": 31, "agent_steps_all_restarts": 620}')
    assert registry.resolve(str(run), cfg).cost == {"env_steps": 31, "agent_steps": 620}
    label2 = registry.resolve(f"GA={run / 'team.npz'}", cfg).label
    assert label2 == "GA"


def test_cli_compare_game_options(tmp_path, capsys):
    cfg = tmp_path / "game.json"
    cfg.write_text('{"n_predators": 8, "max_cycles": 12}')
    assert pursuit(["compare", "--teams", "greedy,distributed", "--episodes", "10", "--config", str(cfg),
                    "--grid-size", "7", "--out", str(tmp_path / "c")]) == 0
    assert "7x7 torus, 8 predators, 1 prey, 12 steps" in (tmp_path / "c" / "compare.md").read_text()
    capsys.readouterr()
    cfg.write_text('{"n_predators": 8, "colour": "red"}')
    assert pursuit(["compare", "--teams", "greedy", "--config", str(cfg), "--out", str(tmp_path / "d")]) == 2
    assert "colour" in capsys.readouterr().err
