"""Behaviour-phase criteria on hand-made trajectories, and the replay itself."""

import numpy as np
import pytest

from evolution.evaluate import play
from evolution.experiments.phases import (
    PhaseCriteria,
    classify,
    closeness,
    longest_run,
    loop_share,
    phase_shares,
)
from evolution.experiments.replay import Trajectories, replay, replay_teams
from evolution.network import NetworkSpec, decode, random_genomes
from pursuit_env import rng as PK
from pursuit_env.config import PursuitConfig

H = W = 10
T = 6
NEIGH = [(5, 4), (5, 6), (4, 5), (6, 5)]  # left, right, up, down of (5, 5)


def make(pred_steps, prey_steps=None, enc=None):
    """One episode: pred_steps is a list of T+1 lists of 5 cells."""
    pred = np.array(pred_steps, np.int64)[None]
    prey = np.array(prey_steps or [[(5, 5)]] * (T + 1), np.int64)[None]
    if enc is None:
        enc = np.zeros((1, T + 1, 1), np.bool_)
        for t in range(T + 1):
            cells = {tuple(c) for c in pred[0, t]}
            enc[0, t, 0] = all(((prey[0, t, 0, 0] + dr) % H, (prey[0, t, 0, 1] + dc) % W) in cells
                               for dr, dc in ((0, -1), (0, 1), (-1, 0), (1, 0)))
    return Trajectories(pred, prey, enc, np.zeros((1, T, 5), np.int64), np.zeros(1), (H, W))


def cat(*trs):
    return Trajectories(*(np.concatenate([getattr(t, f) for t in trs]) for f in
                          ("predators", "prey", "encircled", "actions", "team_reward")), (H, W))


FAR = [(0, 0), (0, 2), (2, 0), (9, 9), (1, 8)]          # all >= 5 from (5, 5)
RING = NEIGH + [(0, 0)]
CLOSE = [(5, 4), (5, 6), (4, 5), (7, 5), (0, 0)]         # 3 adjacent, one 2 away: d4 = 1.25
HALF_RING = [(5, 4), (5, 6), (3, 5), (7, 5), (0, 0)]     # d4 = 1.5


def test_closeness_wraps_around_the_torus():
    tr = make([[(5, 9), (0, 5), (9, 5), (5, 1), (0, 0)]] * (T + 1),
              prey_steps=[[(5, 0)]] * (T + 1))
    # (5,9) and (5,1) are 1 away across the edge; (0,0) is 5, (9,5) 4 + 5, (0,5) 5 + 5
    d = closeness(tr)
    assert d.shape == (1, T + 1)
    assert d[0, 0] == pytest.approx((1 + 1 + 5 + 9) / 4)


def test_far_team_is_phase_1():
    f = classify(make([FAR] * (T + 1)))
    assert f.phase.tolist() == [1]
    assert f.hold.tolist() == [0]


def test_approaching_team_without_capture_is_phase_2():
    f = classify(make([FAR] * 3 + [CLOSE] * 4))
    assert f.approach[0] == pytest.approx(1.25)
    assert f.phase.tolist() == [2]
    # Looser threshold than the team's closeness: no approach, so phase 1.
    assert classify(make([FAR] * 3 + [CLOSE] * 4), PhaseCriteria(approach_d4=1.2)).phase[0] == 1


def test_brief_encirclement_is_phase_2_and_held_one_is_phase_3():
    brief = make([FAR, FAR, RING, RING, FAR, FAR, FAR])        # encircled 2 steps
    held = make([FAR, FAR, RING, RING, RING, FAR, FAR])        # 3 steps
    f = classify(cat(brief, held))
    assert f.hold.tolist() == [2, 3]
    assert f.encircled_steps.tolist() == [2, 3]
    assert f.phase.tolist() == [2, 3]
    assert classify(held, PhaseCriteria(hold_steps=4)).phase[0] == 2


def test_phase_shares():
    st = np.array([[1, 1, 2, 3], [3, 3, 3, 3]])
    np.testing.assert_allclose(phase_shares(st), [[0.5, 0.25, 0.25], [0, 0, 1]])


def test_longest_run():
    flags = np.array([[0, 1, 1, 0, 1, 1, 1], [0] * 7, [1] * 7], np.bool_)
    assert longest_run(flags).tolist() == [3, 0, 7]


def test_formation_riding_along_beside_the_prey_loops():
    # The prey drifts left one cell per step; one predator rides along to its right
    # (the calibration study's local optimum); the rest stay far away.
    prey = [[(5, (5 - t) % W)] for t in range(T + 1)]
    pred = [[(5, (6 - t) % W), (0, 0), (0, 2), (1, 8), (9, 9)] for t in range(T + 1)]
    f = classify(make(pred, prey))
    # steps 1..T all repeat the formation of step 0 (offset (0, +1)), far robots move
    # relative to the prey but are outside the local radius of 2.
    assert f.loop_share[0] == pytest.approx(1.0)
    assert f.looped[0]
    # A team that keeps changing formation does not loop.
    moving = [[(5, 6), (0, 0), (0, 2), (1, 8), (9, 9)], [(5, 7), (0, 0), (0, 2), (1, 8), (9, 9)],
              [(4, 5), (0, 0), (0, 2), (1, 8), (9, 9)], [(6, 5), (0, 0), (0, 2), (1, 8), (9, 9)],
              [(3, 5), (0, 0), (0, 2), (1, 8), (9, 9)], [(7, 5), (0, 0), (0, 2), (1, 8), (9, 9)],
              [(5, 3), (0, 0), (0, 2), (1, 8), (9, 9)]]
    assert loop_share(make(moving))[0] == 0.0


def test_encircled_steps_and_empty_neighbourhoods_are_not_loops():
    assert loop_share(make([RING] * (T + 1)))[0] == 0.0
    assert loop_share(make([FAR] * (T + 1)))[0] == 0.0


def test_replay_is_the_episode_that_play_scores():
    env, spec = PursuitConfig(), NetworkSpec()
    genomes = random_genomes(spec, (3,), np.random.default_rng(1))
    net_of = np.repeat(np.arange(3), 4)[:, None].repeat(env.n_predators, axis=1)
    rng = np.tile(PK.seed_worlds(5, 4, 0), 3)
    tr = replay(genomes, net_of, rng, env, spec)
    res = play(decode(genomes, spec, True), net_of, rng, env, spec)
    np.testing.assert_allclose(tr.team_reward, res.team_reward)
    assert ((tr.encircled[:, 1:, 0]).sum(axis=1) == res.captured_steps).all()
    # replay_teams lays the same worlds out team-major
    tr2 = replay_teams(genomes[:, None], 4, 5, env, spec)
    np.testing.assert_array_equal(tr2.predators, tr.predators)
