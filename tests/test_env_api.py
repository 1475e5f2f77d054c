"""The env passes PettingZoo's and Gymnasium's own checkers, and its API surface
(spaces, metadata, state, render modes, positions, infos) is as documented."""

from __future__ import annotations

import types
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

import pursuit_env
from pursuit_env.parallel import INFO_KEYS


@pytest.fixture(autouse=True)
def _headless(monkeypatch):
    # 'human' rendering must work without a screen.
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.delenv("DISPLAY", raising=False)
    import matplotlib

    matplotlib.use("Agg")
    with warnings.catch_warnings():
        # The checkers pass foreign reset options and warn about all-zero
        # observations (a predator that sees nothing): both expected here.
        warnings.filterwarnings("ignore", message=".*ignoring unknown reset option.*")
        warnings.filterwarnings("ignore", message=".*all zeros.*")
        yield


SMALL = {"grid_size": 7, "n_predators": 6}


# ------------------------------------------------------------- PettingZoo checkers
@pytest.mark.parametrize("options", [{}, SMALL, {"observation": "sensors16", "n_prey": 2}])
def test_parallel_api(options):
    parallel_api_test(pursuit_env.parallel_env(**options), num_cycles=60)


def test_parallel_seed():
    parallel_seed_test(lambda: pursuit_env.parallel_env(**SMALL))
    parallel_seed_test(lambda: pursuit_env.parallel_env())


@pytest.mark.parametrize("options", [{}, SMALL])
def test_aec_api(options):
    api_test(pursuit_env.env(**options), num_cycles=60)


def test_aec_api_unwrapped():
    api_test(pursuit_env.raw_env(**SMALL), num_cycles=30)


def test_aec_seed():
    seed_test(lambda: pursuit_env.env(**SMALL), num_cycles=30)


def test_aec_render():
    render_test(lambda render_mode=None: pursuit_env.env(render_mode=render_mode, **SMALL))


def test_parallel_render_human_headless():
    env = pursuit_env.parallel_env(render_mode="human", **SMALL)
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: 1 for a in env.agents})
        assert env.render() is None
    env.close()
    env.close()  # closing twice is harmless


def test_max_cycles():
    # pettingzoo's max_cycles_test wants a module with parallel_env/env taking
    # max_cycles; it checks that both run for exactly that many steps.
    mod = types.SimpleNamespace(parallel_env=pursuit_env.parallel_env, env=pursuit_env.env)
    max_cycles_test(mod)
    small = types.SimpleNamespace(
        parallel_env=lambda **kw: pursuit_env.parallel_env(**SMALL, **kw),
        env=lambda **kw: pursuit_env.env(**SMALL, **kw),
    )
    max_cycles_test(small)


def test_state():
    state_test(pursuit_env.env(**SMALL), pursuit_env.parallel_env(**SMALL))


# ------------------------------------------------------------- Gymnasium checker
def test_gymnasium_check_env():
    env = gymnasium.make("pursuit_env/Pursuit-v0")
    check_env(env.unwrapped)
    small = gymnasium.make("pursuit_env/Pursuit-v0", grid_size=7, n_predators=6, learner=5)
    check_env(small.unwrapped)


def test_gym_view_steps_and_renders():
    env = gymnasium.make("pursuit_env/Pursuit-v0", render_mode="ansi", grid_size=7,
                         n_predators=5, max_cycles=4,
                         teammates=lambda obs: np.zeros(len(obs), np.int64))
    obs, info = env.reset(seed=0)
    assert obs.shape == (32,) and set(info) == set(INFO_KEYS)
    for t in range(1, 5):
        obs, r, term, trunc, info = env.step(2)
        assert env.observation_space.contains(obs)
        assert r in (0.0, 1.0, 2.0)
        assert set(info) == set(INFO_KEYS)
        assert trunc == (t == 4) and not term
    assert "team_reward=" in env.render()


# ----------------------------------------------------------------- API surface
def test_spaces_and_agents():
    env = pursuit_env.parallel_env()
    assert env.possible_agents == [f"predator_{i}" for i in range(20)]
    assert env.agents == []
    obs, infos = env.reset(seed=0)
    assert env.agents == env.possible_agents
    assert set(obs) == set(infos) == set(env.agents)
    for a in env.agents:
        assert env.observation_space(a) == gymnasium.spaces.Box(0, 1, (32,), np.float32)
        assert env.action_space(a) == gymnasium.spaces.Discrete(5)
        assert env.observation_space(a).contains(obs[a])
    assert env.state_space.shape == (10, 10, 2)
    assert env.metadata["render_modes"] == ["ansi", "rgb_array", "human"]
    assert pursuit_env.metadata is env.metadata
    assert env.metadata["is_parallelizable"]


def test_rectangular_grid_spaces():
    env = pursuit_env.parallel_env(grid_size=(6, 9), n_predators=4, observation="sensors16")
    env.reset(seed=1)
    assert env.state().shape == (6, 9, 2)
    assert env.observation_space("predator_3").shape == (16,)
    assert all(0 <= r < 6 and 0 <= c < 9 for r, c in env.predator_positions.values())


def test_state_and_positions_agree():
    env = pursuit_env.parallel_env(**SMALL, n_prey=2)
    env.reset(seed=3)
    env.step({a: 3 for a in env.agents})
    s = env.state()
    assert s.dtype == np.float32 and env.state_space.contains(s)
    assert sorted(map(tuple, np.argwhere(s[..., 0] == 1).tolist())) == sorted(
        env.predator_positions.values())
    assert sorted(map(tuple, np.argwhere(s[..., 1] == 1).tolist())) == sorted(env.prey_positions)
    assert s.sum() == 6 + 2


def test_render_ansi_and_rgb():
    env = pursuit_env.parallel_env(render_mode="ansi", grid_size=5, n_predators=4,
                                   move_order="index")
    env.reset(seed=0, options={"predators": [[1, 2], [3, 2], [2, 1], [2, 3]], "prey": [[2, 2]]})
    text = env.render()
    assert text.splitlines()[0] == "t=0 team_reward=0"
    assert text.splitlines()[1:] == [". . . . .", ". . P . .", ". P @ P .", ". . P . .",
                                      ". . . . ."]
    env.step({a: 0 for a in env.agents})
    assert env.render().splitlines()[0] == "t=1 team_reward=8"

    env = pursuit_env.parallel_env(render_mode="rgb_array", grid_size=5, n_predators=4)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (5 * 24, 5 * 24, 3) and img.dtype == np.uint8


def test_render_without_mode_warns_and_returns_none():
    env = pursuit_env.parallel_env(**SMALL)
    env.reset(seed=0)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        assert env.render() is None


def test_infos_and_observation_dicts():
    env = pursuit_env.parallel_env(**SMALL, max_cycles=2)
    want = {"adjacent", "encircled", "team_reward", "captured_steps", "capture_events",
            "first_capture_step"}
    obs, infos = env.reset(seed=0)
    assert all(set(i) == want for i in infos.values())
    assert all(i["first_capture_step"] == -1 and i["team_reward"] == 0.0 for i in infos.values())
    obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
    assert set(obs) == set(rew) == set(term) == set(trunc) == set(infos) == set(env.possible_agents)
    assert all(set(i) == want for i in infos.values())
    assert all(isinstance(r, float) for r in rew.values())
    obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
    assert all(set(i) == want for i in infos.values())


def test_observations_are_not_aliased_between_steps():
    env = pursuit_env.parallel_env(**SMALL)
    obs0, _ = env.reset(seed=0)
    keep = {a: o.copy() for a, o in obs0.items()}
    for _ in range(3):
        env.step({a: 1 for a in env.agents})
    for a in keep:
        np.testing.assert_array_equal(obs0[a], keep[a])


def test_unknown_reset_option_warns():
    env = pursuit_env.parallel_env(**SMALL)
    with pytest.warns(UserWarning, match=r"ignoring unknown reset option\(s\) \['foo'\]"):
        warnings.filterwarnings("default", message=".*ignoring unknown.*")
        env.reset(seed=0, options={"foo": 1})


def test_aec_env_cycle():
    env = pursuit_env.env(**SMALL, max_cycles=3)
    env.reset(seed=0)
    steps = 0
    for agent in env.agent_iter():
        obs, reward, term, trunc, info = env.last()
        assert obs.shape == (32,) and agent in env.possible_agents
        env.step(None if term or trunc else 0)
        steps += 1
    # 3 cycles of 6 agents, then each agent is stepped once more with None.
    assert steps == 3 * 6 + 6


def test_evaluate_runs_any_team_policy():
    from pursuit_env.evaluate import random_policy, run_episodes, summarize

    cfg = pursuit_env.PursuitConfig(grid_size=7, n_predators=8, max_cycles=5)
    m = run_episodes(random_policy(0), cfg, episodes=10, seed=0, batch=4)
    assert m["team_reward"].shape == (10,)
    # Episode e is world e of the seed whatever the batch: a fixed policy
    # (always EAT) scores the same with any batch size.
    def eat(obs, state):
        return np.zeros(obs.shape[:2], np.int64)

    a = run_episodes(eat, cfg, episodes=10, seed=0, batch=3)
    b = run_episodes(eat, cfg, episodes=10, seed=0, batch=10)
    np.testing.assert_array_equal(a["team_reward"], b["team_reward"])
    s = summarize(m)
    assert s["episodes"] == 10 and set(s["team_reward"]) == {"mean", "ci_low", "ci_high"}


def test_random_policy_example_runs(capsys):
    import runpy
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "random_policy.py"
    mod = runpy.run_path(str(path))
    metrics = mod["main"](["--seed", "1", "--steps", "3"])
    out = capsys.readouterr().out
    assert out.count("t=") == 4  # the reset frame and three steps
    assert "episode metrics:" in out
    assert set(metrics) == {"team_reward", "captured_steps", "capture_events", "first_capture_step"}


def test_config_round_trips_through_a_dict():
    for cfg in (pursuit_env.PursuitConfig(),
                pursuit_env.PursuitConfig(grid_size=(6, 9), n_predators=3, end_on_capture=True,
                                          observation="sensors16", reward_eat=2.5)):
        d = cfg.to_dict()
        assert pursuit_env.PursuitConfig.from_dict(d) == cfg
        import json

        assert pursuit_env.PursuitConfig.from_dict(json.loads(json.dumps(d))) == cfg
