"""ISAC: soft actor-critic with each predator's critic on its own observation, discrete
actions (BenchMARL's ``IsacConfig``)."""

from __future__ import annotations

from baselines.marl_algorithms._base import MarlAlgorithm

ALGORITHM = MarlAlgorithm(
    name="isac", title="soft actor-critic, each predator's critic on its own observation",
    benchmarl_config="IsacConfig", on_policy=False, act="sample", agent_steps=10_000_000, order=6)
