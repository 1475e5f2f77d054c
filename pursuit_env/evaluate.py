"""Evaluating any team policy on the batched core, and summarising with 95% CIs.

A *team policy* is a callable ``policy(obs, state) -> actions``: ``obs`` is the
(B, N, D) observation array of all predators of B worlds, ``state`` the
:class:`~pursuit_env.core.WorldState` (for policies that need global
positions), and it returns (B, N) integer actions. Scripted teams, evolved
teams and RL agents all take this form, so they are compared on exactly the
same seeds and metric.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pursuit_common.stats import mean_ci, wilson_ci
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit, WorldState

TeamPolicy = Callable[[np.ndarray, WorldState], np.ndarray]

METRICS = ("team_reward", "captured_steps", "capture_events", "captured")

#: The held-out protocol of ``pursuit eval``'s defaults and of the score
#: ``pursuit evolve`` prints at its end: these many episodes from this seed
#: (the team's own random choices seeded with it too), so both report the same
#: number for the same team, as do the README's and docs' tables. Training
#: episodes come from hashed seed streams (``evolution.trainer.derived_seeds``)
#: and do not meet these.
HELD_OUT_EPISODES = 1000
HELD_OUT_SEED = 777


def run_episodes(
    policy: TeamPolicy,
    config: PursuitConfig | None = None,
    episodes: int = 100,
    seed: int = 0,
    batch: int = 256,
) -> dict[str, np.ndarray]:
    """Play ``episodes`` episodes of ``policy`` and return per-episode metrics.

    Episode ``e`` always uses world ``e`` of ``seed``'s sequence, whatever the
    batch size, so two policies given the same seed meet the same initial
    placements. Returns arrays of length ``episodes``: ``team_reward``,
    ``captured_steps``, ``capture_events``, ``first_capture_step`` and
    ``captured`` (1.0 if the prey was encircled at least once).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    core = BatchedPursuit(config or PursuitConfig())
    cfg = core.config
    out: dict[str, list[np.ndarray]] = {k: [] for k in
                                        ("team_reward", "captured_steps", "capture_events",
                                         "first_capture_step")}
    for start in range(0, episodes, batch):
        n = min(batch, episodes - start)
        state = core.reset(seed=seed, n_worlds=n, world_offset=start)
        alive = np.ones(n, np.bool_)
        obs = core.observe(state)
        for _ in range(cfg.max_cycles):
            actions = np.asarray(policy(obs, state), dtype=np.int64)
            # Ended worlds (end_on_capture) stay frozen: their actions become EAT
            # and their metrics are read from the snapshot below.
            actions = np.where(alive[:, None], actions, 0)
            before = state.copy() if cfg.end_on_capture else None
            state, res = core.step(state, actions, inplace=True)
            if before is not None:
                frozen = ~alive
                for f in ("team_reward", "captured_steps", "capture_events", "first_capture"):
                    getattr(state, f)[frozen] = getattr(before, f)[frozen]
            alive &= ~(res.terminated | res.truncated)
            if not alive.any():
                break
            obs = core.observe(state)
        for k, v in core.metrics(state).items():
            out[k].append(v)
    res = {k: np.concatenate(v) for k, v in out.items()}
    res["team_reward"] = res["team_reward"].astype(np.float64)
    res["captured"] = (res["captured_steps"] > 0).astype(np.float64)
    return res


def summarize(metrics: dict[str, np.ndarray]) -> dict[str, Any]:
    """Mean and 95% CI of each metric in :data:`METRICS`, plus the episode count.

    CIs are Student-t intervals (``pursuit_common.stats.mean_ci``); ``captured``
    is the fraction of episodes with a capture, and its CI is the Wilson score
    interval for a proportion (``pursuit_common.stats.wilson_ci``), which stays
    inside [0, 1].
    """
    out: dict[str, Any] = {"episodes": int(len(metrics["team_reward"]))}
    for k in METRICS:
        ci = wilson_ci if k == "captured" else mean_ci
        m, lo, hi = (float(v) for v in ci(metrics[k]))
        out[k] = {"mean": m, "ci_low": lo, "ci_high": hi}
    return out


def random_policy(seed: int = 0) -> TeamPolicy:
    """Uniformly random actions from a seeded numpy generator."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray, state: WorldState) -> np.ndarray:
        return rng.integers(0, 5, size=obs.shape[:2])

    return act
