"""A CleanRL-style single-file loop (the README's snippet): the ParallelEnv's
dicts stacked into one (N, D) tensor, one shared torch policy, a
policy-gradient update per episode. Skipped without torch."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pursuit_env  # noqa: E402

GAME = dict(grid_size=7, n_predators=4, max_cycles=6, observation="sensors16")


def test_cleanrl_style_loop():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    env = pursuit_env.parallel_env(**GAME)
    net = torch.nn.Sequential(torch.nn.Linear(16, 64), torch.nn.Tanh(), torch.nn.Linear(64, 5))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    before = [p.detach().clone() for p in net.parameters()]
    team_rewards = []
    for episode in range(3):
        obs, infos = env.reset(seed=episode)
        logps, rewards = [], []
        while env.agents:
            x = torch.as_tensor(np.stack([obs[a] for a in env.agents]))       # (N, D)
            dist = torch.distributions.Categorical(logits=net(x))
            act = dist.sample()
            logps.append(dist.log_prob(act))
            obs, rew, term, trunc, infos = env.step(dict(zip(env.agents, act.numpy())))
            rewards.append(torch.tensor(list(rew.values())))
        returns = torch.stack(rewards).flip(0).cumsum(0).flip(0)                # (T, N)
        loss = -(torch.stack(logps) * (returns - returns.mean())).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        team_rewards.append(infos["predator_0"]["team_reward"])
        assert team_rewards[-1] == pytest.approx(float(torch.stack(rewards).sum()))
    assert any(not torch.equal(a, b) for a, b in zip(before, net.parameters()))
