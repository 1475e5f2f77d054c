"""The Gymnasium view as Gymnasium's own tools use it: ``gymnasium.make`` in a
fresh process, ``make_vec`` (sync, async with fork and spawn), render modes,
and the info keys."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import pursuit_env  # noqa: F401 - registers the id for the in-process tests
from pursuit_env.parallel import INFO_KEYS

ENV_ID = "pursuit_env:pursuit_env/Pursuit-v0"
SMALL = dict(grid_size=7, n_predators=5, max_cycles=6)
ROOT = Path(__file__).resolve().parents[1]


def test_make_with_the_module_prefix_works_in_a_fresh_process():
    code = (
        "import sys, gymnasium\n"
        "assert 'pursuit_env' not in sys.modules\n"
        "env = gymnasium.make('pursuit_env:pursuit_env/Pursuit-v0', grid_size=7, n_predators=5)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, sorted(info))\n"
    )
    env = {"PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"(32,) {sorted(INFO_KEYS)}"


def test_info_keys_at_reset_equal_those_of_every_step():
    env = gymnasium.make(ENV_ID, **SMALL)
    _, info = env.reset(seed=0)
    assert tuple(info) == INFO_KEYS and info["first_capture_step"] == -1
    done = False
    while not done:
        _, r, term, trunc, info = env.step(env.action_space.sample())
        assert tuple(info) == INFO_KEYS
        done = term or trunc


def test_the_views_give_the_same_infos_for_the_learner():
    # teammates that always stay: the same joint action as a ParallelEnv step
    # with every predator but the learner choosing 0.
    g = gymnasium.make(ENV_ID, teammates=lambda obs: np.zeros(len(obs), np.int64), learner=2,
                       move_order="index", **SMALL).unwrapped
    _, ginfo = g.reset(seed=0)
    p = pursuit_env.parallel_env(move_order="index", **SMALL)
    _, pinfos = p.reset(seed=0, options={"predators": g.world.predators[0].tolist(),
                                         "prey": g.world.prey[0].tolist()})
    p.world.rng[:] = g.world.rng  # the same generator from here on
    assert ginfo == pinfos["predator_2"]
    for action in (1, 3, 2, 0, 4, 0):
        _, _, _, _, ginfo = g.step(action)
        _, _, _, _, pinfos = p.step({a: (action if a == "predator_2" else 0) for a in p.agents})
        assert ginfo == pinfos["predator_2"]


@pytest.mark.parametrize("mode,kwargs", [
    ("sync", {}),
    ("async", {"context": "fork"}),
    ("async", {"context": "spawn"}),
], ids=["sync", "async-fork", "async-spawn"])
def test_make_vec(mode, kwargs):
    envs = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, vector_kwargs=kwargs,
                              **SMALL)
    try:
        obs, infos = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 32)
        assert set(INFO_KEYS) <= set(infos)
        for _ in range(SMALL["max_cycles"] + 2):  # past one episode: autoreset
            obs, rew, term, trunc, infos = envs.step(np.array([2, 2]))
            assert obs.shape == (2, 32) and rew.shape == (2,)
            assert set(INFO_KEYS) <= set(infos)
    finally:
        envs.close()


def test_human_render_mode_is_native(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env = gymnasium.make(ENV_ID, render_mode="human", **SMALL)
    assert env.unwrapped.render_mode == "human"
    wrappers = []
    e = env
    while hasattr(e, "env"):
        wrappers.append(type(e).__name__)
        e = e.env
    assert "HumanRendering" not in wrappers  # Gymnasium's pygame stand-in is not used
    env.reset(seed=0)
    assert env.unwrapped._window is not None  # drawn at reset
    env.step(1)
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone._window is None
    env.close()
    assert env.unwrapped._window is None


@pytest.mark.parametrize("mode", ["ansi", "rgb_array", "human"])
def test_render_before_reset_is_a_clear_error(mode):
    env = gymnasium.make(ENV_ID, render_mode=mode, **SMALL)
    with pytest.raises(RuntimeError, match=r"render\(\) called before reset\(\)"):
        env.unwrapped.render()


def test_bad_render_mode_names_the_allowed_ones():
    # gymnasium.make warns about the unknown mode before the env refuses it.
    with pytest.warns(UserWarning, match="render_mode='video'"), \
            pytest.raises(ValueError, match=r"render_mode must be None or one of .*'human'.*got 'video'"):
        gymnasium.make(ENV_ID, render_mode="video", **SMALL)


@pytest.mark.parametrize("teammates, says", [
    (lambda obs: 0, "the scalar 0"),
    (lambda obs: np.zeros(3, np.int64), "shape (3,)"),
    (lambda obs: np.zeros((len(obs), 1), np.int64), "shape (5, 1)"),
    (lambda obs: [0.5] * len(obs), "shape (5,), dtype float64"),
    (lambda obs: ["up"] * len(obs), "shape (5,)"),
])
def test_a_teammates_callable_off_its_contract_gets_a_clear_error(teammates, says):
    env = gymnasium.make(ENV_ID, teammates=teammates, **SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"teammates must map the \(5, 32\) observations to 5 "
                                         r"integer actions in 0\.\.4") as exc:
        env.step(0)
    assert says in str(exc.value)


def test_teammates_actions_out_of_range_and_a_non_callable_are_refused():
    env = gymnasium.make(ENV_ID, teammates=lambda obs: np.full(len(obs), 5), **SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions in 0\.\.4; it returned values 5\.\.5"):
        env.step(0)
    with pytest.raises(ValueError, match="teammates must be None or a callable"):
        gymnasium.make(ENV_ID, teammates=np.zeros(5, np.int64), **SMALL)


def test_teammates_may_return_a_list_or_integral_floats():
    seen = []

    def stay(obs):
        seen.append(obs.shape)
        return [0.0] * len(obs)

    env = gymnasium.make(ENV_ID, teammates=stay, **SMALL)
    env.reset(seed=0)
    env.step(1)
    assert seen == [(5, 32)]
