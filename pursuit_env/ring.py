"""Who holds a ring: what the four predators beside an encircled prey do, step by step.

A prey is encircled when its four neighbours hold predators; each of them that
chose EAT (action 0) that step earns ``reward_eat``. A ring is held by robots that
may instead push against the prey (a move into its cell: blocked, so the robot
stays and the ring holds) or try another blocked move: the capture counts, the
EAT reward of that robot is lost. :func:`ring_roles` plays a team on the held-out
protocol and classifies every ring robot-step of a *held* ring (the prey
encircled on the same cell before and after the step, so every ring robot could
have eaten):

==============  ==========================================================
``eat``          the robot chose EAT (it earns ``reward_eat``)
``push``         it moved toward the prey (blocked by the prey)
``other``        any other blocked move (into another predator)
==============  ==========================================================

``pursuit eval TEAM --ring`` prints the shares and the EAT reward the non-eating
robots give up per episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.evaluate import TeamPolicy, run_episodes
from pursuit_env.geometry import geometry

#: The action that moves a predator on the prey's neighbour ``d`` (left, right, up,
#: down of the prey) into the prey's cell: from the left neighbour it is "right" (2) ...
PUSH_ACTION = np.array([2, 1, 4, 3], np.int64)
ROLES = ("eat", "push", "other")


class RingCounter:
    """The ``on_step`` of :func:`pursuit_env.evaluate.run_episodes` that counts ring roles."""

    def __init__(self, config: PursuitConfig) -> None:
        g = geometry(config.shape, config.sensor_range, config.prey_sensor_range)
        self.nbr, self.width = g.nbr, g.width
        self.counts = dict.fromkeys(ROLES, 0)
        self.ring_steps = 0  # (prey, step) pairs of a held ring
        self._held: np.ndarray | None = None  # (B, M) prey cell of an encircled prey, else -1

    def __call__(self, actions: np.ndarray, state: WorldState, played: np.ndarray) -> None:
        """Count the roles of this step's held rings."""
        cells = state.prey[..., 0] * self.width + state.prey[..., 1]  # (B, M)
        now = np.where(state.encircled, cells, -1)
        if self._held is None or self._held.shape != now.shape or not state.t.max() > 1:
            before = np.full_like(now, -1)
        else:
            before = self._held
        self._held = now
        held = (now >= 0) & (now == before) & played[:, None]
        if not held.any():
            return
        pcell = state.predators[..., 0] * self.width + state.predators[..., 1]  # (B, N)
        for b, m in zip(*np.nonzero(held)):
            self.ring_steps += 1
            for d in range(4):
                i = np.flatnonzero(pcell[b] == self.nbr[now[b, m], d])[0]
                a = actions[b, i]
                role = "eat" if a == 0 else ("push" if a == PUSH_ACTION[d] else "other")
                self.counts[role] += 1


def ring_roles(policy: TeamPolicy, config: PursuitConfig, episodes: int = 1000, seed: int = 777,
               batch: int = 256) -> dict[str, Any]:
    """Play ``episodes`` of ``policy`` (:func:`~pursuit_env.evaluate.run_episodes`) and count
    the roles of held rings' robots.

    Returns ``ring_robot_steps`` (4 per held-ring step), the share of each role of
    :data:`ROLES`, ``pushers_per_ring`` (the mean number of non-eating robots in a held
    ring) and ``eat_reward_lost`` (``reward_eat`` times the non-eating ring robot-steps,
    per episode: what the robots that hold the ring without eating give up).
    """
    counter = RingCounter(config)
    run_episodes(policy, config, episodes, seed=seed, batch=batch, on_step=counter)
    return {"seed": seed, **ring_summary(counter, config, episodes)}


def ring_summary(counter: RingCounter, config: PursuitConfig, episodes: int) -> dict[str, Any]:
    """:func:`ring_roles`' numbers from a counter that watched ``episodes`` episodes."""
    total = sum(counter.counts.values())
    idle = counter.counts["push"] + counter.counts["other"]
    out: dict[str, Any] = {"episodes": episodes, "ring_robot_steps": total}
    for role in ROLES:
        out[role] = counter.counts[role] / total if total else 0.0
    out["pushers_per_ring"] = idle / counter.ring_steps if counter.ring_steps else 0.0
    out["eat_reward_lost"] = config.reward_eat * idle / episodes
    return out
