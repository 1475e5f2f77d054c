"""Warm-start a PPO policy by imitating a scripted team (behaviour cloning) before RL.

:func:`demonstrations` plays a scripted team (``baselines.scripted``) in the
batched core and records every predator's observation, action and
discounted return. :func:`warm_start` fits the PPO policy's action head to the
actions (cross-entropy) and its value head to the returns (squared error), so
that PPO starts from the script's behaviour with a critic that already values
it, rather than from a uniform policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines import scripted
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit

WARM_STARTS = ("none", *scripted.TEACHERS)


def demonstrations(team: str, config: PursuitConfig, episodes: int, seed: int = 0,
                   gamma: float = 0.99, reward: str = "own", batch: int = 256
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(obs (S, D), actions (S,), returns (S,))`` of ``team`` over ``episodes`` episodes.

    One sample per predator per step. Returns are discounted with ``gamma``
    to the episode's end, on each predator's own reward (``reward="own"``) or
    its world's mean reward (``"team"``). Episodes use the seeds
    ``(seed, 0..episodes-1)`` of the core's seed sequence.
    """
    if team not in scripted.SCRIPTED_TEAMS:
        raise ValueError(f"team must be one of {tuple(scripted.SCRIPTED_TEAMS)}, got {team!r}")
    if reward not in ("own", "team"):
        raise ValueError(f"reward must be one of ('own', 'team'), got {reward!r}")
    policy = scripted.make_team(team, config, seed)
    core = BatchedPursuit(config)
    obs_all, act_all, ret_all = [], [], []
    done_eps = 0
    while done_eps < episodes:
        b = min(batch, episodes - done_eps)
        state = core.reset(seed=seed, n_worlds=b, world_offset=done_eps)
        obs_t, act_t, rew_t, alive_t = [], [], [], []
        alive = np.ones(b, bool)
        for _ in range(config.max_cycles):
            obs = core.observe(state).copy()
            act = np.asarray(policy(obs, state), np.int64)
            state, out = core.step(state, act, inplace=True)
            r = out.rewards.astype(np.float64)
            if reward == "team":
                r = np.repeat(r.mean(axis=1, keepdims=True), config.n_predators, axis=1)
            obs_t.append(obs)
            act_t.append(act)
            rew_t.append(r * alive[:, None])
            alive_t.append(alive.copy())
            alive = alive & ~(out.terminated | out.truncated)
            if not alive.any():
                break
        ret = np.zeros_like(rew_t[0])
        rets = []
        for r in reversed(rew_t):
            ret = r + gamma * ret
            rets.append(ret)
        rets.reverse()
        for o, a, g, al in zip(obs_t, act_t, rets, alive_t, strict=True):
            obs_all.append(o[al].reshape(-1, o.shape[-1]))
            act_all.append(a[al].reshape(-1))
            ret_all.append(g[al].reshape(-1))
        done_eps += b
    return (np.concatenate(obs_all).astype(np.float32), np.concatenate(act_all),
            np.concatenate(ret_all).astype(np.float32))


def warm_start(model: Any, team: str, config: PursuitConfig, episodes: int = 2000, epochs: int = 4,
               batch_size: int = 4096, lr: float = 1e-3, seed: int = 0, reward: str = "own"
               ) -> dict[str, float]:
    """Fit ``model.policy`` (an SB3 PPO ``ActorCriticPolicy``) to ``team``'s play.

    Minimises cross-entropy on the team's actions plus the squared error of
    the value head on the discounted returns (``model.gamma``). Returns the
    final epoch's mean losses and the policy's agreement with the team's
    actions (``{"bc_loss", "value_loss", "agreement"}``).
    """
    obs, act, ret = demonstrations(team, config, episodes, seed=seed, gamma=float(model.gamma),
                                   reward=reward)
    policy = model.policy
    policy.set_training_mode(True)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    x_all = torch.as_tensor(obs)
    a_all = torch.as_tensor(act)
    g_all = torch.as_tensor(ret)
    stats: dict[str, float] = {}
    for _ in range(epochs):
        perm = torch.randperm(len(x_all), generator=gen)
        tot = {"bc_loss": 0.0, "value_loss": 0.0, "agreement": 0.0}
        n = 0
        for start in range(0, len(perm), batch_size):
            idx = perm[start:start + batch_size]
            x, a, g = x_all[idx], a_all[idx], g_all[idx]
            values, log_prob, _ = policy.evaluate_actions(x, a)
            bc = -log_prob.mean()
            vl = torch.nn.functional.mse_loss(values.flatten(), g)
            opt.zero_grad()
            (bc + 0.5 * vl).backward()
            opt.step()
            with torch.no_grad():
                agree = (policy.get_distribution(x).distribution.probs.argmax(1) == a).float().mean()
            k = len(idx)
            tot["bc_loss"] += bc.item() * k
            tot["value_loss"] += vl.item() * k
            tot["agreement"] += float(agree) * k
            n += k
        stats = {key: v / n for key, v in tot.items()}
    policy.set_training_mode(False)
    return stats


__all__ = ["WARM_STARTS", "demonstrations", "warm_start"]
