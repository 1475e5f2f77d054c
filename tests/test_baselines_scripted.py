"""Scripted teams on hand-worked scenarios, plus their contracts (no torch needed)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from baselines import scripted
from baselines.scripted import DOWN, EAT, LEFT, RIGHT, UP
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit
from pursuit_env.evaluate import run_episodes, summarize

# capture-position directions in capture_assignment's targets
D_LEFT, D_RIGHT, D_UP, D_DOWN = 0, 1, 2, 3


def _world(predators, prey, **options):
    cfg = PursuitConfig(n_predators=len(predators), n_prey=len(prey), **options)
    core = BatchedPursuit(cfg)
    state = core.reset(seed=0, n_worlds=1, predators=predators, prey=prey)
    return cfg, core, state


# -- distributed: the Fig. 1 protocol ------------------------------------------
def test_distributed_assignment_order_farthest_first():
    # Prey at (5, 5). Distances: A 4, D 3, B 2, C 2 -> order A, D, B, C.
    #   A (5,1): closest free position left (5,4), 3 away            -> left
    #   D (8,5): down (6,5) is 2 away                                -> down
    #   B (5,3): its closest, left, is taken; right and up are both 3
    #            away, the tie goes left > right > up > down           -> right
    #   C (3,5): the last one, up                                    -> up
    a, b, c, d = (5, 1), (5, 3), (3, 5), (8, 5)
    cfg, core, state = _world([a, b, c, d], [(5, 5)])
    target, rank = scripted.capture_assignment(state)
    assert rank[0].tolist() == [0, 2, 3, 1]
    assert target[0].tolist() == [D_LEFT, D_RIGHT, D_UP, D_DOWN]
    acts = scripted.make_team("distributed", cfg)(core.observe(state), state)
    # each walks a shortest torus path toward its position
    assert acts[0].tolist() == [RIGHT, RIGHT, DOWN, UP]


def test_distributed_fifth_predator_has_no_position_and_plays_greedy():
    # P1 is farthest (4) and takes up; P2 (3) right; P0, P3, P4 tie at 2 and go
    # by index: P0 left, P3 down; P4 gets nothing. P4 sees the prey two cells
    # to its left, so (greedy) it steps left. P2's way left is P4's cell and it
    # has no other shortening move, so it waits (EAT).
    preds = [(5, 3), (1, 5), (5, 8), (7, 5), (5, 7)]
    cfg, core, state = _world(preds, [(5, 5)])
    target, rank = scripted.capture_assignment(state)
    assert rank[0].tolist() == [2, 0, 1, 3, -1]
    assert target[0].tolist() == [D_LEFT, D_UP, D_RIGHT, D_DOWN, -1]
    acts = scripted.make_team("distributed", cfg)(core.observe(state), state)
    assert acts[0].tolist() == [RIGHT, DOWN, EAT, UP, LEFT]


def test_distributed_eats_on_its_position_and_sidesteps_a_blocked_cell():
    # P0 (4,1) is farthest and takes left (5,4); P1 (4,2) takes up (4,5).
    # P0's longer gap is horizontal but (4,2) is P1's cell, so it goes down.
    cfg, core, state = _world([(4, 1), (4, 2)], [(5, 5)])
    target, rank = scripted.capture_assignment(state)
    assert target[0].tolist() == [D_LEFT, D_UP] and rank[0].tolist() == [0, 1]
    acts = scripted.make_team("distributed", cfg)(core.observe(state), state)
    assert acts[0].tolist() == [DOWN, RIGHT]
    # A predator already on its capture position EATs.
    cfg, core, state = _world([(5, 1), (4, 5)], [(5, 5)])
    target, _ = scripted.capture_assignment(state)
    assert target[0].tolist() == [D_LEFT, D_UP]
    acts = scripted.make_team("distributed", cfg)(core.observe(state), state)
    assert acts[0].tolist() == [RIGHT, EAT]


def test_distributed_nearest_variant_reverses_the_order():
    a, b, c, d = (5, 1), (5, 3), (3, 5), (8, 5)
    _, _, state = _world([a, b, c, d], [(5, 5)])
    target, rank = scripted.capture_assignment(state, order="nearest")
    # B and C (2 away) first, by index: B left, C up; then D down; A right.
    assert rank[0].tolist() == [3, 0, 1, 2]
    assert target[0].tolist() == [D_RIGHT, D_LEFT, D_UP, D_DOWN]


def test_distributed_walks_to_encirclement():
    # Four predators two or three cells out, one per side: the prey steps down,
    # the ring closes at step 2 and holds, everyone EATing, to the end.
    cfg, core, state = _world([(5, 3), (5, 7), (3, 5), (8, 5)], [(5, 5)], move_order="index")
    team = scripted.make_team("distributed", cfg)
    for _ in range(cfg.max_cycles):
        state, out = core.step(state, team(core.observe(state), state), inplace=True)
    assert state.first_capture[0] == 2 and state.captured_steps[0] == 19
    assert out.rewards[0].tolist() == [2.0, 2.0, 2.0, 2.0]


def test_distributed_needs_state():
    cfg = PursuitConfig()
    with pytest.raises(ValueError, match="global positions"):
        scripted.make_team("distributed", cfg)(np.zeros((1, 20, 32), np.float32), None)


# -- greedy --------------------------------------------------------------------------
def test_greedy_moves_toward_a_prey_in_sight_and_eats_beside_it():
    # P0 sees the prey 2 to its right; P1 is below the prey (prey up, k=1);
    # P2 sees the prey 2 above it; P3 sees nothing.
    preds = [(5, 3), (6, 5), (7, 5), (0, 0)]
    cfg, core, state = _world(preds, [(5, 5)])
    obs = core.observe(state)
    team = scripted.make_team("greedy", cfg)
    acts = team(obs, state)
    assert acts[0, :3].tolist() == [RIGHT, EAT, UP]
    assert 1 <= acts[0, 3] <= 4  # explores with a move, never EAT
    # it reads the observations only
    assert team(obs, None)[0, :3].tolist() == [RIGHT, EAT, UP]


def test_greedy_prefers_the_nearest_sighting():
    # Two prey: one 2 to the left, one adjacent below -> EAT.
    cfg, core, state = _world([(5, 5)], [(5, 3), (6, 5)])
    assert scripted.make_team("greedy", cfg)(core.observe(state), state)[0, 0] == EAT
    # Two prey 2 away, left and down: direction order -> left.
    cfg, core, state = _world([(5, 5)], [(5, 3), (7, 5)])
    assert scripted.make_team("greedy", cfg)(core.observe(state), state)[0, 0] == LEFT


def test_greedy_sensor_range_3():
    cfg, core, state = _world([(5, 2), (0, 0)], [(5, 5)], sensor_range=3, prey_sensor_range=2)
    assert scripted.make_team("greedy", cfg)(core.observe(state), state)[0, 0] == RIGHT


# -- contracts -------------------------------------------------------------------------
def test_team_names_and_errors():
    assert tuple(scripted.SCRIPTED_TEAMS) == ("random", "greedy", "distributed")
    assert scripted.TEACHERS == ("greedy", "distributed")
    cfg = PursuitConfig()
    with pytest.raises(ValueError, match="random, greedy, distributed"):
        scripted.make_team("nope", cfg)
    with pytest.raises(ValueError, match="bad distributed variant"):
        scripted.make_team("distributed:sideways", cfg)
    with pytest.raises(ValueError, match="obs must have shape"):
        scripted.make_team("greedy", cfg)(np.zeros((2, 3, 32), np.float32), None)


@pytest.mark.parametrize("name", ["random", "greedy", "distributed"])
def test_actions_valid_and_batch_size_free(name):
    cfg = PursuitConfig()
    a = run_episodes(scripted.make_team(name, cfg, seed=3), cfg, episodes=40, seed=11, batch=40)
    b = run_episodes(scripted.make_team(name, cfg, seed=3), cfg, episodes=40, seed=11, batch=7)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    core = BatchedPursuit(cfg)
    state = core.reset(seed=1, n_worlds=64)
    acts = scripted.make_team(name, cfg)(core.observe(state), state)
    assert acts.shape == (64, 20) and acts.dtype == np.int64
    assert acts.min() >= 0 and acts.max() <= 4


def test_random_team_is_uniform_and_seeded():
    cfg = PursuitConfig()
    core = BatchedPursuit(cfg)
    state = core.reset(seed=1, n_worlds=500)
    obs = core.observe(state)
    acts = scripted.make_team("random", cfg, seed=0)(obs, state)
    counts = np.bincount(acts.ravel(), minlength=5) / acts.size
    assert np.all(np.abs(counts - 0.2) < 0.02)
    assert not np.array_equal(acts, scripted.make_team("random", cfg, seed=1)(obs, state))
    np.testing.assert_array_equal(acts, scripted.make_team("random", cfg, seed=0)(obs, state))


def test_scripted_teams_rank_as_expected():
    cfg = PursuitConfig()
    s = {n: summarize(run_episodes(scripted.make_team(n, cfg), cfg, 300, seed=5))
         for n in ("random", "greedy", "distributed")}
    assert s["random"]["team_reward"]["mean"] < 12
    assert s["greedy"]["team_reward"]["mean"] > 30
    assert s["distributed"]["team_reward"]["mean"] > 30
    assert s["greedy"]["captured"]["mean"] > 0.3


def test_importing_baselines_needs_no_torch():
    code = ("import sys; import baselines, baselines.scripted, baselines.compare, baselines.cli; "
            "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
