"""``pursuit eval``: a saved team plays its own game (game flags change it, a flag that
changes the network's inputs is refused), and one held-out protocol (episodes, seed)
shared with the score ``pursuit evolve`` prints at its end."""

from __future__ import annotations

import json

import pytest

from pursuit.cli import build_parser
from pursuit.cli import main as pursuit
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

TINY_GAME = ["--grid-size", "7", "--n-predators", "5", "--max-cycles", "6"]


def _eval_json(capsys, *argv: str) -> dict:
    assert pursuit(["eval", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_eval_help_states_its_defaults(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default {HELD_OUT_EPISODES})" in text and f"(default {HELD_OUT_SEED})" in text
    assert "the protocol of the score pursuit evolve prints at its end" in text


def test_evolve_final_line_is_what_pursuit_eval_reports(tmp_path, capsys):
    out = tmp_path / "run"
    assert pursuit(["evolve", "--paper", "--generations", "3", "--population", "16",
                    "--final-episodes", "2", "--no-gif", "--no-progress", "--out", str(out),
                    *TINY_GAME]) == 0
    final = capsys.readouterr().out.splitlines()[0]
    assert final.startswith(f"best team on {HELD_OUT_EPISODES} held-out episodes "
                            f"(seed {HELD_OUT_SEED}, as pursuit eval scores it): team reward ")
    s = _eval_json(capsys, str(out))                   # the defaults, the run's own game
    assert (s["episodes"], s["seed"]) == (HELD_OUT_EPISODES, HELD_OUT_SEED)
    summary = json.loads((out / "summary.json").read_text())["held_out"]
    assert summary["seed"] == HELD_OUT_SEED
    assert summary["team_reward"] == s["team_reward"]  # the same episodes, the same number
    assert f"team reward {s['team_reward']['mean']:.1f}," in final


def test_game_flags_change_an_evolved_runs_own_game(tmp_path, capsys):
    out = tmp_path / "run"
    assert pursuit(["evolve", "--paper", "--generations", "2", "--population", "16",
                    "--final-episodes", "1", "--eval-episodes", "1", "--no-gif", "--no-progress",
                    "--out", str(out), "--observation", "sensors16", *TINY_GAME]) == 0
    capsys.readouterr()
    own = _eval_json(capsys, str(out), "--episodes", "30")
    walk = _eval_json(capsys, str(out), "--episodes", "30", "--prey-policy", "stationary")
    assert own != walk  # the run's 7x7 game with 5 robots, now with a prey that never moves
    assert pursuit(["eval", str(out), "--observation", "paper32"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "observation 'paper32' (given by --observation) conflicts with" in err
    assert "trained with observation 'sensors16'" in err


@pytest.mark.rl
def test_sb3_model_trained_on_sensors16_evaluates_without_repeating_the_flag(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "ppo"
    assert pursuit(["baseline", "train", "ppo", "--timesteps", "100", "--warm-start", "none",
                    "--n-worlds", "1", "--set", "n_steps=20", "--set", "batch_size=20",
                    "--set", "n_epochs=1", "--set", "net_arch=[8]", "--no-progress",
                    "--observation", "sensors16", "--prey-policy", "random_ties",
                    "--out", str(out), *TINY_GAME]) == 0
    capsys.readouterr()
    assert json.loads((out / "model.json").read_text())["config"]["observation"] == "sensors16"
    own = _eval_json(capsys, str(out), "--episodes", "20")
    same = _eval_json(capsys, str(out), "--episodes", "20", "--observation", "sensors16",
                      "--prey-policy", "random_ties", *TINY_GAME)
    assert own["team_reward"] == same["team_reward"]  # the sidecar's game, flags or not
    other = _eval_json(capsys, str(out), "--episodes", "20", "--prey-policy", "stationary")
    assert other["team_reward"] != own["team_reward"]
    assert pursuit(["eval", str(out / "model.zip"), "--observation", "paper32"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "observation 'paper32' (given by --observation) conflicts with" in err
    assert "model.json" in err
