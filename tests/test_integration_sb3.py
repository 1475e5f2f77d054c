"""Stable-Baselines3 with one policy shared by all predators, through both
routes of the README: the native VecEnv over the batched core and SuperSuit.
Skipped without stable-baselines3."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

import supersuit as ss  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

import pursuit_env  # noqa: E402
from baselines.vec_env import PursuitVecEnv  # noqa: E402
from pursuit_env import PursuitConfig  # noqa: E402
from pursuit_env.parallel import INFO_KEYS  # noqa: E402

pytestmark = pytest.mark.rl
GAME = dict(grid_size=7, n_predators=4, max_cycles=5, observation="sensors16")


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def test_native_vec_env_snippet():
    vec = PursuitVecEnv(n_worlds=4, config=PursuitConfig(**GAME), seed=0)  # 4 x 4 = 16 slots
    model = PPO("MlpPolicy", vec, n_steps=10, batch_size=80, n_epochs=1, device="cpu", seed=0)
    model.learn(320)
    assert vec.num_envs == 16 and model.num_timesteps >= 320
    obs = vec.reset()
    actions, _ = model.predict(obs)
    assert actions.shape == (16,)


def test_supersuit_snippet():
    env = pursuit_env.parallel_env(**GAME)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)              # one slot per predator
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    # no seed=: SB3 would call ConcatVecEnv.seed, which SuperSuit does not have
    model = PPO("MlpPolicy", vec, n_steps=10, batch_size=80, n_epochs=1, device="cpu")
    model.learn(160)
    assert vec.num_envs == 8 and model.num_timesteps >= 160
    obs = vec.reset()
    assert obs.shape == (8, 16)
    _, _, dones, infos = vec.step(np.zeros(8, np.int64))
    assert all(set(INFO_KEYS) <= set(i) for i in infos)


def test_supersuit_route_with_sb3_seeding():
    from baselines.vec_env import make_vec_env

    vec = make_vec_env("supersuit", n_worlds=2, config=PursuitConfig(**GAME), seed=0)
    model = PPO("MlpPolicy", vec, n_steps=10, batch_size=80, n_epochs=1, device="cpu", seed=0)
    model.learn(160)
    assert model.num_timesteps >= 160
