"""VDN: per-predator Q-networks whose values add up to the team's (BenchMARL's ``VdnConfig``)."""

from __future__ import annotations

from baselines.marl_algorithms._base import MarlAlgorithm

ALGORITHM = MarlAlgorithm(
    name="vdn", title="value decomposition, the team's value the sum of the predators'",
    benchmarl_config="VdnConfig", on_policy=False, act="argmax", agent_steps=10_000_000, order=3)
