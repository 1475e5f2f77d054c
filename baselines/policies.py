"""Feature extractors for the SB3 baselines' policies.

:class:`SensorBits` feeds the network the first ``n_bits`` entries of the
observation. On the paper's observation (``"paper32"``: the 16 sensor bits
followed by an exact copy) ``n_bits=16`` gives the policy the ``"sensors16"``
view -- the same information without the duplicate -- while the model still
takes the game's 32 inputs, so it plays the paper's game unchanged.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

POLICY_INPUTS = ("all", "sensors16")


class SensorBits(BaseFeaturesExtractor):
    """The first ``n_bits`` observation entries as the features (no parameters)."""

    def __init__(self, observation_space: gym.spaces.Box, n_bits: int = 16) -> None:
        dim = int(observation_space.shape[0])
        if not 1 <= n_bits <= dim:
            raise ValueError(f"n_bits must be in 1..{dim}, got {n_bits!r}")
        super().__init__(observation_space, features_dim=n_bits)
        self.n_bits = n_bits

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """``observations[:, :n_bits]`` as floats."""
        return observations[:, : self.n_bits].float()


def policy_kwargs(net_arch: list[int], inputs: str, n_sensor_bits: int) -> dict:
    """SB3 ``policy_kwargs`` for an MLP policy reading ``inputs`` (see :data:`POLICY_INPUTS`)."""
    if inputs not in POLICY_INPUTS:
        raise ValueError(f"policy_inputs must be one of {POLICY_INPUTS}, got {inputs!r}")
    kw: dict = {"net_arch": list(net_arch)}
    if inputs == "sensors16":
        kw["features_extractor_class"] = SensorBits
        kw["features_extractor_kwargs"] = {"n_bits": n_sensor_bits}
    return kw


__all__ = ["POLICY_INPUTS", "SensorBits", "policy_kwargs"]
