"""MAPPO: PPO with a centralised critic on the global state (BenchMARL's ``MappoConfig``)."""

from __future__ import annotations

from typing import Any

from baselines.marl_algorithms._base import MarlAlgorithm


def configure(ac: Any, cfg: Any, options: dict[str, Any]) -> None:
    """PPO's settings from the run's config."""
    ac.entropy_coef, ac.clip_epsilon, ac.lmbda = cfg.entropy_coef, cfg.clip_epsilon, cfg.lmbda


ALGORITHM = MarlAlgorithm(
    name="mappo", title="PPO, centralised critic on the global state",
    benchmarl_config="MappoConfig", on_policy=True, act="sample", agent_steps=20_000_000,
    configure=configure, order=0)
