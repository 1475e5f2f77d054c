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
    on_step: Callable[[np.ndarray, WorldState, np.ndarray], None] | None = None,
) -> dict[str, np.ndarray]:
    """Play ``episodes`` episodes of ``policy`` and return per-episode metrics.

    Episode ``e`` always uses world ``e`` of ``seed``'s sequence, whatever the
    batch size, so two policies given the same seed meet the same initial
    placements. Returns arrays of length ``episodes``: ``team_reward``,
    ``captured_steps``, ``capture_events``, ``first_capture_step`` and
    ``captured`` (1.0 if the prey was encircled at least once).

    ``on_step(actions, state, played)``, if given, is called after every step with the
    (B, N) actions just played, the state after them and the (B,) worlds that played
    the step (an ended world of ``end_on_capture`` does not): how analyses such as
    :func:`pursuit_env.ring.ring_roles` watch the episodes without a loop of their own.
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
            if on_step is not None:
                on_step(actions, state, alive.copy())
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


def metric_bounds(config: PursuitConfig | None, metrics: dict[str, np.ndarray] | None = None
                  ) -> dict[str, tuple[float | None, float | None]]:
    """The range ``(low, high)`` of each metric of :data:`METRICS` (``None``: unbounded).

    Captured steps lie in ``[0, max_cycles]``, capture events are counts (>= 0),
    ``captured`` is 0 or 1. A team reward is a sum of non-negative counts
    weighted by ``reward_adjacent`` and ``reward_eat``: >= 0 when both weights
    are. Without ``config`` the game's weights are unknown: the reward's floor
    is 0 unless ``metrics`` holds a negative reward.
    """
    steps_hi = float(config.max_cycles) if config is not None else None
    if config is not None:
        reward_lo = 0.0 if min(config.reward_adjacent, config.reward_eat) >= 0 else None
    else:
        seen = metrics.get("team_reward") if metrics else None
        reward_lo = 0.0 if seen is None or len(seen) == 0 or np.min(seen) >= 0 else None
    return {"team_reward": (reward_lo, None), "captured_steps": (0.0, steps_hi),
            "capture_events": (0.0, None), "captured": (0.0, 1.0)}


def held_out_score(make_team: Callable[[int], TeamPolicy], config: PursuitConfig,
                   episodes: int = HELD_OUT_EPISODES, batch: int = 256) -> dict[str, Any]:
    """The held-out score of a team: what every learner's final line and summary.json report.

    ``make_team(seed)`` builds the team with its own random choices seeded by
    ``seed``; it is called with :data:`HELD_OUT_SEED`, and the team plays
    ``episodes`` episodes of ``config`` from that seed, exactly as
    ``pursuit eval FOLDER`` plays the saved team by default, so the two print
    the same numbers. Returns :func:`summarize`'s dict plus ``seed``.
    """
    team = make_team(HELD_OUT_SEED)
    out = summarize(run_episodes(team, config, episodes, seed=HELD_OUT_SEED, batch=batch), config)
    out["seed"] = HELD_OUT_SEED
    return out


def summarize(metrics: dict[str, np.ndarray], config: PursuitConfig | None = None
              ) -> dict[str, Any]:
    """Mean and 95% CI of each metric in :data:`METRICS`, plus the episode count.

    CIs are Student-t intervals (``pursuit_common.stats.mean_ci``) clipped to
    the metric's range (:func:`metric_bounds`; ``config`` is the game played,
    for the exact range); ``captured`` is the fraction of episodes with a
    capture, and its CI is the Wilson score interval for a proportion
    (``pursuit_common.stats.wilson_ci``), which stays inside [0, 1].
    """
    out: dict[str, Any] = {"episodes": int(len(metrics["team_reward"]))}
    bounds = metric_bounds(config, metrics)
    for k in METRICS:
        if k == "captured":
            m, lo, hi = (float(v) for v in wilson_ci(metrics[k]))
        else:
            m, lo, hi = (float(v) for v in mean_ci(metrics[k], bounds=bounds[k]))
        out[k] = {"mean": m, "ci_low": lo, "ci_high": hi}
    return out


def random_policy(seed: int = 0) -> TeamPolicy:
    """Uniformly random actions from a seeded numpy generator."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray, state: WorldState) -> np.ndarray:
        return rng.integers(0, 5, size=obs.shape[:2])

    return act
