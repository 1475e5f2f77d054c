"""Linear schedules of PPO's entropy coefficient and learning rate over a whole training run.

SB3's own ``learning_rate`` schedule restarts with every ``learn`` call, and a
curriculum (:mod:`baselines.curriculum`) calls ``learn`` once per stage. These
schedules run on the model's global step count instead: value
``start + (end - start) * num_timesteps / total``, applied before each update.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


def linear(start: float, end: float | None, done: int, total: int) -> float:
    """``start`` moved linearly to ``end`` over ``total`` steps, after ``done`` steps (clipped)."""
    if end is None or total <= 0:
        return float(start)
    p = min(max(done / total, 0.0), 1.0)
    return float(start + (end - start) * p)


class LinearSchedules(BaseCallback):
    """Set ``model.ent_coef`` and the learning rate from the global step count.

    Args:
        total: agent-steps of the whole run (all curriculum stages).
        ent_coef: ``(start, end)``; ``end=None`` keeps the coefficient constant.
        learning_rate: ``(start, end)``; ``end=None`` keeps the rate constant.
    """

    def __init__(self, total: int, ent_coef: tuple[float, float | None],
                 learning_rate: tuple[float, float | None]) -> None:
        super().__init__()
        self.total = int(total)
        self.ent = ent_coef
        self.lr = learning_rate

    def _apply(self) -> None:
        model: Any = self.model
        done = int(model.num_timesteps)
        if hasattr(model, "ent_coef"):
            model.ent_coef = linear(*self.ent, done, self.total)
        lr = linear(*self.lr, done, self.total)
        model.learning_rate = lr  # what a saved model rebuilds its schedule from
        model.lr_schedule = lambda _progress: lr

    def _on_training_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:  # runs just before the update that follows the rollout
        self._apply()


__all__ = ["LinearSchedules", "linear"]
