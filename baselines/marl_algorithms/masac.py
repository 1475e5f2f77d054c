"""MASAC: soft actor-critic with a centralised critic on the global state, discrete actions
(BenchMARL's ``MasacConfig``)."""

from __future__ import annotations

from baselines.marl_algorithms._base import MarlAlgorithm

ALGORITHM = MarlAlgorithm(
    name="masac", title="soft actor-critic, centralised critic on the global state",
    benchmarl_config="MasacConfig", on_policy=False, act="sample", agent_steps=10_000_000, order=5)
