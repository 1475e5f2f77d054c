"""IQL: independent Q-learning, each predator's Q-network on its own reward
(BenchMARL's ``IqlConfig``)."""

from __future__ import annotations

from baselines.marl_algorithms._base import MarlAlgorithm

ALGORITHM = MarlAlgorithm(
    name="iql", title="independent Q-learning (one shared Q-network, no mixer)",
    benchmarl_config="IqlConfig", on_policy=False, act="argmax", agent_steps=10_000_000, order=4)
