"""AgileRL: IPPO over AgileRL's vectorised PettingZoo env; the predators
share one network (AgileRL groups ``predator_0 .. predator_{N-1}`` by their
``predator`` prefix). Skipped without agilerl, which pins pettingzoo and
tensordict versions that torchrl does not accept: it lives in its own venv
(see docs/integrations.md)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("agilerl")

import torch  # noqa: E402
from agilerl.algorithms import IPPO  # noqa: E402
from agilerl.vector.pz_async_vec_env import AsyncPettingZooVecEnv  # noqa: E402

import pursuit_env  # noqa: E402

pytestmark = pytest.mark.slow
GAME = dict(grid_size=7, n_predators=4, max_cycles=5, observation="sensors16")


def test_ippo_with_one_shared_network_learns():
    torch.set_num_threads(1)
    env = AsyncPettingZooVecEnv([lambda: pursuit_env.parallel_env(**GAME) for _ in range(2)])
    try:
        agents = env.agents
        agent = IPPO([env.single_observation_space(a) for a in agents],
                     [env.single_action_space(a) for a in agents], agent_ids=agents,
                     learn_step=20, batch_size=20, update_epochs=1)
        assert list(agent.actors) == ["predator"]  # one network for every predator
        before = [p.detach().clone() for p in agent.actors["predator"].parameters()]
        obs, info = env.reset(seed=0)
        fields = [{a: [] for a in agents} for _ in range(6)]
        done = {a: np.zeros(2) for a in agents}
        for _ in range(agent.learn_step // 2):
            action, log_prob, _, value = agent.get_action(obs=obs, infos=info)
            next_obs, reward, term, trunc, info = env.step(action)
            for a in obs:
                for f, x in zip(fields, (obs[a], action[a], log_prob[a], reward[a], done[a], value[a])):
                    f[a].append(x)
            done = {a: np.logical_or(term[a], trunc[a]).astype(float) for a in term}
            obs = next_obs
        states, actions, log_probs, rewards, dones, values = fields
        agent.learn((states, actions, log_probs, rewards, dones, values, obs, done))
        after = list(agent.actors["predator"].parameters())
        assert any(not torch.equal(a, b) for a, b in zip(before, after))
        assert np.isfinite(agent.test(pursuit_env.parallel_env(**GAME), loop=1))
    finally:
        env.close()
