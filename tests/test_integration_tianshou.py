"""Tianshou: ``PettingZooEnv`` over the AEC env and one DQN shared by every
predator (the README's snippet), trained briefly with the off-policy trainer.
Skipped without tianshou."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("tianshou")

import torch  # noqa: E402
from tianshou.algorithm import DQN  # noqa: E402
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy  # noqa: E402
from tianshou.algorithm.multiagent.marl import MultiAgentOffPolicyAlgorithm  # noqa: E402
from tianshou.algorithm.optim import AdamOptimizerFactory  # noqa: E402
from tianshou.data import Collector, VectorReplayBuffer  # noqa: E402
from tianshou.env import DummyVectorEnv, PettingZooEnv  # noqa: E402
from tianshou.trainer import OffPolicyTrainerParams  # noqa: E402
from tianshou.utils.net.common import Net  # noqa: E402

import pursuit_env  # noqa: E402

pytestmark = pytest.mark.slow
GAME = dict(grid_size=7, n_predators=4, max_cycles=5, observation="sensors16")


def make_env() -> PettingZooEnv:
    """The README's Tianshou env."""
    return PettingZooEnv(pursuit_env.env(**GAME))


def test_pettingzoo_env_wrapper_plays_an_episode():
    env = make_env()
    obs, info = env.reset(seed=0)
    assert obs["obs"].shape == (16,) and obs["mask"] == [True] * 5
    steps, done = 0, False
    while not done:
        obs, rew, term, trunc, info = env.step(1)
        steps += 1
        done = term or trunc
    assert steps == GAME["n_predators"] * GAME["max_cycles"] and trunc
    assert np.asarray(rew).shape == (GAME["n_predators"],)


def test_one_dqn_shared_by_every_predator_trains():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    env = make_env()
    net = Net(state_shape=env.observation_space.shape[0], action_shape=5, hidden_sizes=[64, 64])
    policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space, eps_training=0.1)
    dqn = DQN(policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.95, target_update_freq=100)
    algo = MultiAgentOffPolicyAlgorithm(algorithms=[dqn] * len(env.agents), env=env)
    before = [p.detach().clone() for p in net.parameters()]
    collector = Collector(algo, DummyVectorEnv([make_env, make_env]), VectorReplayBuffer(5_000, 2),
                          exploration_noise=True)
    collector.reset()
    stats = algo.run_training(OffPolicyTrainerParams(
        training_collector=collector, max_epochs=1, epoch_num_steps=80,
        collection_step_num_env_steps=40, batch_size=32,
        update_step_num_gradient_steps_per_sample=0.25, test_step_num_episodes=0, verbose=False))
    assert stats.train_step >= 80 and stats.update_step > 0
    assert any(not torch.equal(a, b) for a, b in zip(before, net.parameters()))  # it learned
    # one network: every agent's policy is the same object
    assert len({id(p) for p in algo.policy.policies.values()}) == 1
