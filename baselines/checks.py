"""Hyper-parameter overrides (``pursuit baseline train --set KEY=VALUE``) checked up front.

Stable-Baselines3 checks some values with ``assert`` deep inside a model's
constructor (a traceback after the folder is made) and accepts others that make
no sense. Each override is checked here against its type and range, with a
one-line error naming it, before anything is written.
"""

from __future__ import annotations

import math
from typing import Any

# name -> (kind, low, high): kind "int" or "float"; bounds inclusive.
_RULES: dict[str, tuple[str, float, float]] = {
    "n_worlds": ("int", 1, 100_000),
    "n_steps": ("int", 1, 10_000_000),
    "batch_size": ("int", 2, 10_000_000),
    "n_epochs": ("int", 1, 10_000),
    "learning_rate": ("float", 1e-12, 10.0),
    "gamma": ("float", 0.0, 1.0),
    "gae_lambda": ("float", 0.0, 1.0),
    "ent_coef": ("float", 0.0, 1e3),
    "buffer_size": ("int", 1, 100_000_000),
    "learning_starts": ("int", 0, 1_000_000_000),
    "train_freq": ("int", 1, 1_000_000),
    "gradient_steps": ("int", 1, 1_000_000),
    "target_update_interval": ("int", 1, 1_000_000_000),
    "exploration_fraction": ("float", 0.0, 1.0),
    "exploration_final_eps": ("float", 0.0, 1.0),
    "ent_coef_end": ("float", 0.0, 1e3),
    "learning_rate_end": ("float", 1e-12, 10.0),
    "warm_start_episodes": ("int", 1, 10_000_000),
}
#: Options that may also be ``None`` (``--set KEY=null``): "no schedule".
_NULLABLE = ("ent_coef_end", "learning_rate_end")


def check_overrides(algo: str, overrides: dict[str, Any]) -> None:
    """Raise ValueError naming the first override of ``algo`` with a bad type or value."""
    for key, value in overrides.items():
        if key == "net_arch":
            if not (isinstance(value, list) and value
                    and all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 65536
                            for x in value)):
                raise ValueError(f"net_arch must be a non-empty list of layer sizes in 1..65536, "
                                 f"got {value!r}")
            continue
        if key not in _RULES or (value is None and key in _NULLABLE):
            continue  # unknown names are reported by sb3_agents.train with the allowed list
        kind, low, high = _RULES[key]
        ok_type = (isinstance(value, int) if kind == "int" else isinstance(value, int | float))
        if isinstance(value, bool) or not ok_type or (kind == "float" and not math.isfinite(value)) \
                or not low <= value <= high:
            what = "an integer" if kind == "int" else "a number"
            raise ValueError(f"{algo} option {key} must be {what} in [{low:g}, {high:g}], "
                             f"got {value!r}")
    if algo == "ppo":
        n_steps, n_worlds = overrides.get("n_steps"), overrides.get("n_worlds")
        if n_steps is not None and n_worlds is not None and n_steps * n_worlds < 2:
            raise ValueError("ppo needs n_steps x n_worlds x n_predators > 1")
