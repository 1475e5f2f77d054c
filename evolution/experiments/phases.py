"""The paper's three behaviour stages (Sec. 4.2), here called *behaviour phases* (the
word "stage" names a curriculum step), each a measurable criterion on one episode.

The paper (Sec. 4.2) sees (1) robots that "didn't intend to approach or to
catch (or encircle) the prey", (2) robots that "could catch the prey in front
of themselves or move toward the direction of the prey" but "often fell into
the infinite-loop so that they could not catch preys continuously", and (3)
robots that "never fell into the infinite-loop", holding the prey (Fig. 12).

Measured on a recorded episode (``replay.Trajectories``; prey 0):

``closeness``  d4(t) = mean toroidal Manhattan distance from the prey to its
               four nearest predators after step t (1.0 exactly when the prey
               is encircled). The *approach* measure is its mean over the second
               half of the episode (steps T/2+1..T).
``hold``       the longest run of consecutive steps with the prey encircled.
``loop``       the share of steps t >= 1 whose *local joint state* (the set of
               offsets from the prey of the predators within distance 2, on
               the torus) already occurred at an earlier step, counting only
               steps with a predator that close and the prey not encircled:
               the team repeats a formation around the prey without closing
               it. Robots are identical under ``class`` evaluation, so the
               state is the unordered set of offsets. An episode *loops* when
               this share is at least 0.25.

Phases (:class:`PhaseCriteria` holds the thresholds):

1. **no approach**: no encirclement at all, and mean d4 over the second half
   above ``approach_d4``.
2. **approach, no stable capture**: approaches (d4 at most ``approach_d4``) or
   encircles the prey at some step, but never holds it ``hold_steps``
   consecutive steps. The loop measure says how many of these episodes repeat
   a joint state ("caught in loops"); it is reported beside the phase shares.
3. **stable encirclement**: the prey is encircled ``hold_steps`` or more
   consecutive steps.

Default thresholds come from reference teams (``docs/experiments.md``): a
random team's second-half d4 is 2.44 on average (10% quantile 2.10, so 1.75
almost never calls it approaching); a team that rides left beside the prey
(the calibration study's local optimum) loops in 33% of its episodes, a random
team in 10%.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evolution.experiments.replay import Trajectories

PHASES = ("no approach", "approach, no stable capture", "stable encirclement")


@dataclass(frozen=True)
class PhaseCriteria:
    """Thresholds of the phase classification.

    Attributes:
        approach_d4: mean distance of the 4 nearest predators (second half of
            the episode) at or below which the team counts as approaching.
        hold_steps: consecutive encircled steps that make an encirclement stable.
        loop_radius: predators within this distance of the prey form the local
            joint state of the loop measure.
        loop_share: an episode *loops* when at least this share of its steps
            repeat an earlier local joint state.
    """

    approach_d4: float = 1.75
    hold_steps: int = 3
    loop_radius: int = 2
    loop_share: float = 0.25

    def __post_init__(self) -> None:
        if not 1.0 <= float(self.approach_d4) < 100:
            raise ValueError(f"approach_d4 must be >= 1, got {self.approach_d4!r}")
        if isinstance(self.hold_steps, bool) or not isinstance(self.hold_steps, int) \
                or self.hold_steps < 1:
            raise ValueError(f"hold_steps must be an integer >= 1, got {self.hold_steps!r}")


@dataclass
class EpisodeFeatures:
    """Per-episode measures (arrays of length B) and the phase of each episode."""

    d4: np.ndarray          # (B, T + 1) closeness over time
    approach: np.ndarray    # (B,) mean d4 over the second half
    hold: np.ndarray        # (B,) longest run of encircled steps
    encircled_steps: np.ndarray  # (B,)
    loop_share: np.ndarray  # (B,) share of steps repeating an earlier joint state
    looped: np.ndarray      # (B,) loop_share >= criteria.loop_share
    phase: np.ndarray       # (B,) 1, 2 or 3


def closeness(tr: Trajectories, k: int = 4) -> np.ndarray:
    """d4(t): mean distance from prey 0 to its ``k`` nearest predators, (B, T + 1)."""
    h, w = tr.shape
    diff = np.abs(tr.predators - tr.prey[:, :, :1, :])  # (B, T+1, N, 2)
    dr = np.minimum(diff[..., 0], h - diff[..., 0])
    dc = np.minimum(diff[..., 1], w - diff[..., 1])
    d = np.sort(dr + dc, axis=2)[:, :, :k]
    return d.mean(axis=2)


def longest_run(flags: np.ndarray) -> np.ndarray:
    """Longest run of True along the last axis, (B,)."""
    best = np.zeros(flags.shape[0], np.int64)
    cur = np.zeros(flags.shape[0], np.int64)
    for t in range(flags.shape[1]):
        cur = np.where(flags[:, t], cur + 1, 0)
        best = np.maximum(best, cur)
    return best


def loop_share(tr: Trajectories, radius: int = 2) -> np.ndarray:
    """Share of steps 1..T that repeat an earlier local joint state, (B,).

    The local state after step t is the set of predator offsets from prey 0
    within toroidal distance ``radius``. Steps with no predator that close, or
    with the prey encircled, never count as repeats (standing guard over a
    caught prey is the goal, not a loop).
    """
    h, w = tr.shape
    rel = (tr.predators - tr.prey[:, :, :1, :]) % np.array([h, w])
    dr = np.minimum(rel[..., 0], h - rel[..., 0])
    dc = np.minimum(rel[..., 1], w - rel[..., 1])
    near = (dr + dc) <= radius
    code = np.where(near, rel[..., 0] * w + rel[..., 1], -1)
    code = np.sort(code, axis=2)  # (B, T+1, N), order-free
    t1 = code.shape[1]
    same = (code[:, :, None, :] == code[:, None, :, :]).all(axis=3)  # (B, T+1, T+1)
    earlier = np.tril(np.ones((t1, t1), np.bool_), k=-1)              # t' < t
    repeat = (same & earlier).any(axis=2)[:, 1:]
    counted = near[:, 1:].any(axis=2) & ~tr.encircled[:, 1:, 0]
    return (repeat & counted).sum(axis=1) / max(1, t1 - 1)


def classify(tr: Trajectories, criteria: PhaseCriteria | None = None) -> EpisodeFeatures:
    """Measure every episode of ``tr`` and give its phase (1, 2 or 3)."""
    c = criteria or PhaseCriteria()
    d4 = closeness(tr)
    t = d4.shape[1] - 1
    approach = d4[:, t // 2 + 1:].mean(axis=1)
    enc = tr.encircled[:, 1:, 0]
    hold = longest_run(enc)
    phase = np.where(hold >= c.hold_steps, 3,
                     np.where((approach <= c.approach_d4) | (hold > 0), 2, 1))
    loops = loop_share(tr, c.loop_radius)
    return EpisodeFeatures(d4=d4, approach=approach, hold=hold,
                           encircled_steps=enc.sum(axis=1), loop_share=loops,
                           looped=loops >= c.loop_share, phase=phase.astype(np.int64))


def phase_shares(phase: np.ndarray) -> np.ndarray:
    """Share of phases 1, 2, 3 along the last axis: (..., 3)."""
    return np.stack([(phase == s).mean(axis=-1) for s in (1, 2, 3)], axis=-1)
