"""QMIX: per-predator Q-networks and a monotonic mixer on the global state
(BenchMARL's ``QmixConfig``)."""

from __future__ import annotations

from typing import Any

from baselines.marl_algorithms._base import MarlAlgorithm, Setting


def configure(ac: Any, cfg: Any, options: dict[str, Any]) -> None:
    """The mixer's width."""
    ac.mixing_embed_dim = options["mixing_embed_dim"]


ALGORITHM = MarlAlgorithm(
    name="qmix", title="value decomposition, monotonic mixer on the global state",
    benchmarl_config="QmixConfig", on_policy=False, act="argmax", agent_steps=10_000_000,
    settings={"mixing_embed_dim": Setting(32, 1, 4096, integer=True,
                                          help="width of the mixing network's embedding")},
    configure=configure, order=2)
