"""The SB3 trainers' reporting callbacks: a progress bar, the team's metrics in TensorBoard.

The held-out evaluation during training (``HeldOutEvalCallback``) plays the live
model as a team, so it stays beside the team policy in :mod:`baselines.sb3_agents`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


class TqdmCallback(BaseCallback):
    """A tqdm progress bar over agent-steps (SB3's own needs ``rich``)."""

    def __init__(self, total: int, disable: bool = False) -> None:
        super().__init__()
        self.total = total
        self.disable = disable
        self._bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self._bar = tqdm(total=self.total, unit="step", unit_scale=True, disable=self.disable,
                         desc="training")

    def _on_step(self) -> bool:
        self._bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self._bar.close()


class TeamMetricsCallback(BaseCallback):
    """Log the team's episode metrics (``pursuit/*``) to TensorBoard.

    Reads ``team_reward``, ``captured_steps`` and ``capture_events`` from the
    infos of ending episodes; slots are world-major, so only slot ``b * N``
    (predator 0 of each world) is counted, once per world-episode.
    """

    def __init__(self, n_predators: int) -> None:
        super().__init__()
        self.n = n_predators
        self._buf: dict[str, list[float]] = {"team_reward": [], "captured_steps": [],
                                             "capture_events": [], "captured": []}

    def _on_step(self) -> bool:
        dones = self.locals.get("dones")
        if dones is None or not np.any(dones):
            return True
        infos = self.locals["infos"]
        for k in np.flatnonzero(dones):
            if k % self.n or "team_reward" not in infos[k]:
                continue
            info = infos[k]
            for key in ("team_reward", "captured_steps", "capture_events"):
                self._buf[key].append(float(info[key]))
            self._buf["captured"].append(float(info["captured_steps"] > 0))
        return True

    def _flush(self) -> None:
        if self._buf["team_reward"]:
            for key, vals in self._buf.items():
                self.logger.record(f"pursuit/{key}", float(np.mean(vals)))
            self._buf = {k: [] for k in self._buf}

    def _on_rollout_end(self) -> None:
        self._flush()
