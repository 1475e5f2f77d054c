"""``pursuit eval`` / ``pursuit compare``: every team kind plays the game the flags say (or is
refused in one line naming the flag), one held-out protocol, intervals inside the metric's range."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines import compare as cmp
from baselines import marl_policy, scripted
from evolution.network import NetworkSpec
from evolution.teams import EvolvedTeam
from pursuit.cli import main as pursuit
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import (
    HELD_OUT_SEED,
    held_out_score,
    metric_bounds,
    run_episodes,
    summarize,
)

MARL = Path(__file__).resolve().parents[1] / "results" / "models" / "marl" / "mappo_s0"
FLAGS = {"--grid-size": ("grid_size", 12), "--n-predators": ("n_predators", 6),
         "--prey-policy": ("prey_policy", "stationary"), "--max-cycles": ("max_cycles", 7)}


def _eval_json(capsys, *argv: str) -> dict:
    assert pursuit(["eval", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _one_line_error(capsys, argv: list[str]) -> str:
    assert pursuit(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def _expected(team, game: PursuitConfig, episodes: int, seed: int = HELD_OUT_SEED) -> dict:
    s = summarize(run_episodes(team, game, episodes, seed=seed), game)
    return {k: s[k] for k in ("team_reward", "captured_steps", "capture_events", "captured")}


def _evolved_folder(tmp_path: Path, game: PursuitConfig) -> Path:
    spec = NetworkSpec(n_descriptors=30)
    genomes = np.random.default_rng(4).integers(0, 2, (1, spec.genome_bits))
    EvolvedTeam(genomes, spec, game).save(tmp_path / "team.npz")
    return tmp_path / "team.npz"


# -- game flags for every team kind --------------------------------------------------
@pytest.mark.parametrize("flag", sorted(FLAGS))
def test_a_marl_folder_plays_the_game_the_flags_say(capsys, flag):
    name, value = FLAGS[flag]
    got = _eval_json(capsys, str(MARL), "--episodes", "12", flag, str(value))
    saved = marl_policy.load_policy(MARL)[1]
    game = saved.replace({name: value})
    team, _ = marl_policy.load_policy(MARL, game, seed=HELD_OUT_SEED)
    want = _expected(team, game, 12)
    assert {k: got[k] for k in want} == want
    default = _eval_json(capsys, str(MARL), "--episodes", "12")
    assert {k: default[k] for k in want} != want  # not the default game's numbers


def test_pursuit_eval_marl_grid_size_12_plays_12x12(capsys, monkeypatch):
    import pursuit_env.evaluate as E

    played = []
    real = E.BatchedPursuit

    def spy(cfg):
        played.append(cfg.shape)
        return real(cfg)

    monkeypatch.setattr(E, "BatchedPursuit", spy)
    _eval_json(capsys, str(MARL), "--episodes", "3", "--grid-size", "12")
    assert played == [(12, 12)]


def test_a_marl_folder_refuses_input_flags_by_name(capsys):
    err = _one_line_error(capsys, ["eval", str(MARL), "--observation", "sensors16"])
    assert "observation 'sensors16' (given by --observation) conflicts with" in err
    assert "trained with observation 'paper32'" in err
    err = _one_line_error(capsys, ["eval", str(MARL), "--sensor-range", "3"])
    assert "--sensor-range" in err


def test_scripted_and_evolved_teams_play_the_flags_game(tmp_path, capsys):
    small = PursuitConfig(grid_size=7, n_predators=5, max_cycles=6, observation="sensors16")
    team = _evolved_folder(tmp_path, small)
    got = _eval_json(capsys, str(team), "--episodes", "10", "--grid-size", "9")
    game = small.replace({"grid_size": 9})
    base = EvolvedTeam.load(team)
    want = _expected(EvolvedTeam(base.genomes, base.spec, game, HELD_OUT_SEED), game, 10)
    assert {k: got[k] for k in want} == want
    got = _eval_json(capsys, "greedy", "--episodes", "10", "--grid-size", "9", "--max-cycles", "5")
    game = PursuitConfig(grid_size=9, max_cycles=5)
    want = _expected(scripted.make_team("greedy", game, HELD_OUT_SEED), game, 10)
    assert {k: got[k] for k in want} == want
    err = _one_line_error(capsys, ["eval", str(team), "--observation", "paper32"])
    assert "--observation" in err and "sensors16" in err


# -- pursuit compare: each saved model reads its own inputs, or a refusal naming the flag ---------
def test_compare_plays_a_sensors16_model_on_its_own_inputs(tmp_path, capsys):
    small = PursuitConfig(observation="sensors16")
    team = _evolved_folder(tmp_path, small)
    out = tmp_path / "c"
    assert pursuit(["compare", "--teams", f"evo={team},greedy", "--episodes", "8",
                    "--out", str(out)]) == 0
    md = (out / "compare.md").read_text()
    assert "evo reads its own inputs: observation sensors16" in md
    assert f"evaluation seed {HELD_OUT_SEED}" in md
    capsys.readouterr()
    err = _one_line_error(capsys, ["compare", "--teams", f"{team},greedy", "--episodes", "8",
                                   "--observation", "paper32", "--out", str(tmp_path / "d")])
    assert "reads the inputs of observation 'sensors16'" in err
    assert "pass --observation sensors16" in err
    assert not (tmp_path / "d" / "compare.md").exists()
    assert pursuit(["compare", "--teams", f"{team},greedy", "--episodes", "8",
                    "--observation", "sensors16", "--out", str(tmp_path / "e")]) == 0


def test_compare_row_is_what_pursuit_eval_prints(tmp_path, capsys):
    """One held-out protocol: the same seed and the same team seed by default."""
    out = tmp_path / "c"
    assert pursuit(["compare", "--teams", f"{MARL},greedy", "--episodes", "15",
                    "--out", str(out)]) == 0
    capsys.readouterr()
    row = next(r for r in cmp_rows(out) if r["team"] == "MAPPO")
    s = _eval_json(capsys, str(MARL), "--episodes", "15")
    assert float(row["team_reward"]) == pytest.approx(s["team_reward"]["mean"])
    assert float(row["capture_rate"]) == pytest.approx(s["captured"]["mean"])


def cmp_rows(out: Path) -> list[dict]:
    import csv

    with open(out / "compare.csv") as f:
        return list(csv.DictReader(f))


def test_held_out_score_seeds_the_team_and_the_episodes_with_one_seed(capsys):
    game = marl_policy.load_policy(MARL)[1].replace({"max_cycles": 6})
    score = held_out_score(lambda s: marl_policy.load_policy(MARL, game, seed=s)[0], game,
                           episodes=20)
    s = _eval_json(capsys, str(MARL), "--episodes", "20", "--max-cycles", "6")
    assert score["seed"] == HELD_OUT_SEED == s["seed"]
    assert score["team_reward"] == s["team_reward"] and score["captured"] == s["captured"]
    assert cmp.EVAL_SEED == HELD_OUT_SEED


# -- intervals inside the metric's range ---------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 40), p=st.floats(0.0, 1.0), max_cycles=st.integers(1, 30),
       seed=st.integers(0, 2**32 - 1))
def test_intervals_stay_in_the_metrics_range(n, p, max_cycles, seed):
    rng = np.random.default_rng(seed)
    # Skewed samples near both ends of the range: mostly 0 with a few large values, or the max.
    hit = rng.random(n) < p
    steps = np.where(hit, rng.integers(0, max_cycles + 1, n), np.where(rng.random(n) < 0.5, 0,
                                                                       max_cycles)).astype(float)
    metrics = {"team_reward": steps * rng.integers(0, 5, n), "captured_steps": steps,
               "capture_events": np.minimum(steps, rng.integers(0, 3, n)).astype(float),
               "captured": (steps > 0).astype(float)}
    game = PursuitConfig(max_cycles=max_cycles)
    for config in (game, None):
        s = summarize(metrics, config)
        for k, (lo, hi) in metric_bounds(game).items():
            assert s[k]["ci_low"] <= s[k]["mean"] <= s[k]["ci_high"]
            assert lo is None or s[k]["ci_low"] >= lo
            if config is not None:
                assert hi is None or s[k]["ci_high"] <= hi


def test_pursuit_eval_never_prints_a_negative_interval(capsys):
    # A random team on a big grid rarely captures: its t-interval would reach below 0.
    assert pursuit(["eval", "random", "--episodes", "40", "--grid-size", "30"]) == 0
    out = capsys.readouterr().out
    for line in out.splitlines()[1:]:
        lo, hi = line.split("[")[1].rstrip("]").split(",")
        assert float(lo) >= 0.0 and float(hi) >= float(lo)


def test_negative_reward_weights_keep_the_unclipped_floor():
    game = PursuitConfig(reward_adjacent=-1.0)
    assert metric_bounds(game)["team_reward"] == (None, None)
    assert metric_bounds(None, {"team_reward": np.array([-1.0, 2.0])})["team_reward"] == (None, None)


@pytest.mark.rl
@pytest.mark.slow
def test_a_sensors16_sb3_model_in_eval_and_compare(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from baselines import sb3_agents

    game = PursuitConfig(grid_size=7, n_predators=5, max_cycles=6, observation="sensors16")
    model = tmp_path / "ppo"
    sb3_agents.train("ppo", 200, seed=0, out=model, config=game, progress=False,
                     tensorboard=False, n_worlds=1, n_steps=20, batch_size=50, n_epochs=1,
                     warm_start_episodes=2)
    got = _eval_json(capsys, str(model), "--episodes", "6", "--grid-size", "9")
    played = game.replace({"grid_size": 9})
    team = sb3_agents.load_policy(str(model / "model.zip"), played, seed=HELD_OUT_SEED)
    want = _expected(team, played, 6)
    assert {k: got[k] for k in want} == want
    out = tmp_path / "c"
    assert pursuit(["compare", "--teams", f"sb3={model},greedy", "--episodes", "6",
                    "--out", str(out)]) == 0
    assert "sb3 reads its own inputs: observation sensors16" in (out / "compare.md").read_text()
    capsys.readouterr()
    err = _one_line_error(capsys, ["compare", "--teams", f"{model},greedy", "--episodes", "6",
                                   "--observation", "paper32", "--out", str(tmp_path / "d")])
    assert "pass --observation sensors16" in err
