"""Bad input fails loudly: ValueError whose message names the field or agent
and what is allowed (config, reset options, step actions, core arrays)."""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import BatchedPursuit, PursuitConfig


# ------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"observation": "paper64"}, r"observation must be one of \('paper32', 'sensors16'\)"),
        ({"move_order": "sorted"}, r"move_order must be one of \('random', 'index'\)"),
        ({"sensor_range": 0}, r"sensor_range must be an integer >= 1, got 0"),
        ({"prey_sensor_range": 0}, r"prey_sensor_range must be an integer >= 1"),
        ({"max_cycles": 0}, r"max_cycles must be an integer >= 1"),
        ({"n_predators": 0}, r"n_predators must be an integer >= 1"),
        ({"n_predators": 2.5}, r"n_predators must be an integer"),
        ({"n_prey": -1}, r"n_prey must be an integer >= 0"),
        ({"grid_size": 0}, r"grid_size must be an integer >= 1"),
        ({"grid_size": 5, "n_predators": 25}, r"n_predators \+ n_prey must be at most .*25"),
        ({"grid_size": 4}, r"grid_size must be at least .* = 5"),
        ({"grid_size": 7, "sensor_range": 4}, r"grid_size must be at least .* = 9"),
        ({"grid_size": 5, "sensor_range": 1, "prey_sensor_range": 3},
         r"grid_size must be at least 2 \* max\(sensor_range, prey_sensor_range\)"),
        ({"grid_size": (10, 4)}, r"grid_size must be at least .*\(10, 4\)"),
        ({"grid_size": (5, 5, 5)}, r"grid_size must be an int or a pair \(H, W\)"),
        ({"grid_size": (5,)}, r"grid_size must be an int or a pair"),
        ({"grid_size": (5, "6")}, r"grid_size\[1\] must be an integer"),
        ({"grid_size": True}, r"grid_size must be an integer"),
        ({"reward_adjacent": "1"}, r"reward_adjacent must be a real number"),
        ({"reward_eat": float("nan")}, r"reward_eat must be a finite real number"),
        ({"end_on_capture": 1}, r"end_on_capture must be True or False"),
    ],
)
def test_bad_config(options, match):
    with pytest.raises(ValueError, match=match):
        PursuitConfig(**options)
    with pytest.raises(ValueError, match=match):
        pursuit_env.parallel_env(**options)


def test_unknown_config_key():
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['grid'\]; allowed: "):
        PursuitConfig.from_dict({"grid": 10})
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['grid'\]; allowed: "):
        pursuit_env.parallel_env(grid=10)


def test_bad_render_mode():
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['ansi'"):
        pursuit_env.parallel_env(render_mode="video")


# -------------------------------------------------------------------- reset options
def _env():
    return pursuit_env.parallel_env(grid_size=5, n_predators=2, n_prey=1)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"predators": [[5, 0], [1, 1]], "prey": [[2, 2]]},
         r"predators\[0\] = \[5, 0\] is outside the grid: rows 0..4, cols 0..4"),
        ({"predators": [[0, 0], [1, -1]], "prey": [[2, 2]]},
         r"predators\[1\] = \[1, -1\] is outside the grid"),
        ({"predators": [[0, 0], [1, 1]], "prey": [[2, 7]]}, r"prey\[0\] = \[2, 7\] is outside"),
        ({"predators": [[0, 0], [0, 0]], "prey": [[2, 2]]},
         r"distinct cells; \[0, 0\] is used twice"),
        ({"predators": [[0, 0], [2, 2]], "prey": [[2, 2]]}, r"distinct cells; \[2, 2\]"),
        ({"predators": [[0, 0]], "prey": [[2, 2]]}, r"predators must hold exactly 2 cells, got 1"),
        ({"predators": [[0, 0], [1, 1], [3, 3]], "prey": [[2, 2]]},
         r"predators must hold exactly 2 cells, got 3"),
        ({"predators": [[0, 0], [1, 1]], "prey": []}, r"prey must hold exactly 1 cells, got 0"),
        ({"predators": [[0, 0], [1, 1]], "prey": [[2, 2], [3, 3]]},
         r"prey must hold exactly 1 cells, got 2"),
        ({"predators": [[0, 0], [1, 1]]}, r"'predators' and 'prey' must be given together"),
        ({"prey": [[2, 2]]}, r"'predators' and 'prey' must be given together"),
        ({"predators": [[0.5, 0], [1, 1]], "prey": [[2, 2]]}, r"predators must hold integer cells"),
        ({"predators": [0, 0, 1, 1], "prey": [[2, 2]]}, r"predators must be a list of \[row, col\]"),
    ],
)
def test_bad_reset_options(options, match):
    env = _env()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)
    # The same check in the core.
    core = BatchedPursuit(grid_size=5, n_predators=2, n_prey=1)
    with pytest.raises(ValueError, match=match):
        core.reset(seed=0, predators=options.get("predators"), prey=options.get("prey"))


def test_bad_reset_options_after_an_unseeded_reset_too():
    env = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"predators\[0\] = \[9, 9\] is outside"):
        env.reset(options={"predators": [[9, 9], [0, 0]], "prey": [[1, 1]]})


@pytest.mark.parametrize("seed", [-1, 1.5, "7", True])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match=r"seed must be a non-negative integer or None"):
        _env().reset(seed=seed)


# ---------------------------------------------------------------------------- step
def _stepped_env():
    env = _env()
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("action", [5, -1, 1.5, "a", True, None, [1], np.float32(2.0)])
def test_bad_action_value(action):
    env = _stepped_env()
    with pytest.raises(ValueError, match=r"action for predator_1 must be an integer in 0\.\.4 "
                                         r"\(0 EAT, 1 left, 2 right, 3 up, 4 down\), got "):
        env.step({"predator_0": 0, "predator_1": action})


@pytest.mark.parametrize("action", [np.int64(3), np.int8(0), np.array(4), 2])
def test_integer_like_actions_are_accepted(action):
    env = _stepped_env()
    env.step({"predator_0": action, "predator_1": 0})


def test_missing_agent():
    env = _stepped_env()
    with pytest.raises(ValueError, match=r"missing action for agent 'predator_1'"):
        env.step({"predator_0": 0})


def test_unknown_agent():
    env = _stepped_env()
    with pytest.raises(ValueError, match=r"unknown agent 'predator_7'; agents are "
                                         r"predator_0..predator_1"):
        env.step({"predator_0": 0, "predator_1": 0, "predator_7": 0})


def test_actions_not_a_dict():
    env = _stepped_env()
    with pytest.raises(ValueError, match=r"actions must be a dict \{agent: action\}, got list"):
        env.step([0, 0])


def test_bad_step_does_not_change_the_world():
    env = _stepped_env()
    before = env.world.copy()
    with pytest.raises(ValueError):
        env.step({"predator_0": 1, "predator_1": 9})
    for f in ("predators", "prey", "grid", "rng", "t"):
        np.testing.assert_array_equal(getattr(env.world, f), getattr(before, f))


def test_step_before_reset():
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        _env().step({"predator_0": 0, "predator_1": 0})


# ---------------------------------------------------------------------- core arrays
@pytest.mark.parametrize(
    ("actions", "match"),
    [
        (np.zeros((2, 3), np.int64), r"actions must have shape \(2, 2\) \(worlds, predators\)"),
        (np.full((2, 2), 5), r"actions must be integers in 0\.\.4"),
        (np.full((2, 2), -1), r"actions must be integers in 0\.\.4"),
        (np.full((2, 2), 1.5), r"actions must be integers in 0\.\.4, got dtype float64"),
        (np.ones((2, 2), np.bool_), r"actions must be integers in 0\.\.4, got dtype bool"),
    ],
)
def test_core_bad_actions(actions, match):
    core = BatchedPursuit(grid_size=5, n_predators=2)
    state = core.reset(seed=0, n_worlds=2)
    with pytest.raises(ValueError, match=match):
        core.step(state, actions)


@pytest.mark.parametrize("n_worlds", [0, -3, 2.0, True])
def test_core_bad_n_worlds(n_worlds):
    with pytest.raises(ValueError, match=r"n_worlds must be an integer >= 1"):
        BatchedPursuit(grid_size=5, n_predators=2).reset(seed=0, n_worlds=n_worlds)


def test_gym_view_bad_input():
    from pursuit_env.gym_view import PursuitGymEnv

    with pytest.raises(ValueError, match=r"learner must be an integer in 0\.\.3"):
        PursuitGymEnv(grid_size=5, n_predators=4, learner=4)
    env = PursuitGymEnv(grid_size=5, n_predators=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an integer in 0\.\.4"):
        env.step(7)
