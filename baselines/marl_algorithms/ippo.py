"""IPPO: PPO with each predator's critic on its own observation (BenchMARL's ``IppoConfig``)."""

from __future__ import annotations

from baselines.marl_algorithms._base import MarlAlgorithm
from baselines.marl_algorithms.mappo import configure

ALGORITHM = MarlAlgorithm(
    name="ippo", title="PPO, each predator's critic on its own observation",
    benchmarl_config="IppoConfig", on_policy=True, act="sample", agent_steps=20_000_000,
    configure=configure, order=1)
