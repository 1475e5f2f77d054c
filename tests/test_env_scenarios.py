"""Hand-worked scenarios of the rules (docs/rules.md), one small world each.

Every test places the agents exactly through ``reset(options=...)`` and checks
the outcome worked out by hand in its comments. Grids are drawn with rows going
down and columns going right; ``P0``.. are predators by index, ``o`` a prey.
Unless a test says otherwise the world is 7 x 7, sensor ranges are 2 and
``move_order="index"`` (predator 0 moves first).

A prey at (r, c) of a 7 x 7 world with range 2 sees only the cells
(r, c +- 1), (r, c +- 2), (r +- 1, c), (r +- 2, c), modulo 7; the tests put the
prey where it sees none of the predators unless the scenario is about that.
"""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env

EAT, LEFT, RIGHT, UP, DOWN = range(5)


def make(n_predators: int, n_prey: int = 1, grid_size: int | tuple = 7, **options):
    options.setdefault("move_order", "index")
    return pursuit_env.parallel_env(grid_size=grid_size, n_predators=n_predators, n_prey=n_prey,
                                    **options)


def start(env, predators, prey, seed=0):
    obs, _ = env.reset(seed=seed, options={"predators": predators, "prey": prey})
    return obs


def step(env, *actions):
    """Step with ``actions[i]`` for predator i."""
    return env.step({f"predator_{i}": a for i, a in enumerate(actions)})


def preds(env):
    return [env.predator_positions[a] for a in env.possible_agents]


def rewards_list(rewards):
    return [rewards[f"predator_{i}"] for i in range(len(rewards))]


# --------------------------------------------------------------------------- torus
@pytest.mark.parametrize(
    ("start_cell", "action", "end_cell"),
    [
        # left edge, row 0:  P . . . . . .  ->  . . . . . . P   (col -1 -> 6)
        ((0, 0), LEFT, (0, 6)),
        ((6, 6), RIGHT, (6, 0)),  # right edge: col 6 + 1 = 7 -> 0
        ((0, 6), UP, (6, 6)),  # top edge: row 0 - 1 = -1 -> 6
        ((6, 0), DOWN, (0, 0)),  # bottom edge: row 6 + 1 = 7 -> 0
    ],
)
def test_predator_wraps_across_each_edge(start_cell, action, end_cell):
    # One predator in a corner, the prey in the middle at (3, 3): the prey sees
    # row 3 and column 3 only, so it never sees the corner and just steps left.
    env = make(1)
    start(env, [start_cell], [(3, 3)])
    step(env, action)
    assert preds(env) == [end_cell]
    assert env.prey_positions == [(3, 2)]


@pytest.mark.parametrize(
    ("predators", "prey", "end_cell"),
    [
        # No predator in sight: the prey steps left, col 0 -> 6.
        ([(0, 3)], (3, 0), (3, 6)),
        # Left, right and down neighbours are predators, only up (6, 3) is free:
        #   row 6: . . . . . . .   <- (6, 3) is "up" of (0, 3) across the top edge
        #   row 0: . . P o P . .
        #   row 1: . . . P . . .
        # up (6,3): d to (0,2)=1+1, (0,4)=1+1, (1,3)=min(5,2)=2 -> 6 > stay 1+1+1=3.
        ([(0, 2), (0, 4), (1, 3)], (0, 3), (6, 3)),
        # Mirror image at the bottom edge: only down (0, 3) is free.
        ([(6, 2), (6, 4), (5, 3)], (6, 3), (0, 3)),
        # Left, up, down are predators, only right (3, 0) is free (across the
        # right edge): right: d to (3,5)=min(5,2)=2, (2,6)=1+1, (4,6)=1+1 -> 6 > 3.
        ([(3, 5), (2, 6), (4, 6)], (3, 6), (3, 0)),
    ],
)
def test_prey_wraps_across_each_edge(predators, prey, end_cell):
    env = make(len(predators))
    start(env, predators, [prey])
    step(env, *[EAT] * len(predators))
    assert env.prey_positions == [end_cell]
    assert preds(env) == [tuple(p) for p in predators]


# ------------------------------------------------------------------ blocked moves
def test_move_blocked_by_a_predator_that_stays():
    #  row 3: . P0 P1 . . . .    P0 tries right into P1, which EATs: blocked.
    env = make(2)
    start(env, [(3, 1), (3, 2)], [(6, 5)])
    step(env, RIGHT, EAT)
    assert preds(env) == [(3, 1), (3, 2)]


def test_move_blocked_by_the_prey_even_if_it_then_leaves():
    #  row 3: . . P0 o . . .   P0 tries right into the prey: blocked (predators
    #  move before the prey). The prey then sees P0 at left k=1:
    #    left (3,2) occupied; right (3,4): d=2; up (2,3): d=1+1=2;
    #    down (4,3): d=2; stay: d=1  -> tie of 2 between right, up, down -> right.
    env = make(1)
    start(env, [(3, 2)], [(3, 3)])
    step(env, RIGHT)
    assert preds(env) == [(3, 2)]
    assert env.prey_positions == [(3, 4)]


def test_chain_moving_right_rear_first_only_the_front_moves():
    #  row 3: P0 P1 P2 . . . .  all move right; index order: P0 (blocked by P1),
    #  P1 (blocked by P2), P2 moves  ->  P0 P1 . P2 . . .
    env = make(3)
    start(env, [(3, 0), (3, 1), (3, 2)], [(6, 5)])
    step(env, RIGHT, RIGHT, RIGHT)
    assert preds(env) == [(3, 0), (3, 1), (3, 3)]


def test_chain_moving_right_front_first_all_move():
    #  row 3: P2 P1 P0 . . . .  all move right; P0 goes first into a free cell,
    #  then P1 into the cell P0 left, then P2  ->  . P2 P1 P0 . . .
    env = make(3)
    start(env, [(3, 2), (3, 1), (3, 0)], [(6, 5)])
    step(env, RIGHT, RIGHT, RIGHT)
    assert preds(env) == [(3, 3), (3, 2), (3, 1)]


@pytest.mark.parametrize("first_is_left", [True, False])
def test_two_predators_into_one_cell_the_lower_index_wins(first_is_left):
    #  row 3: . . A . B . .   A moves right, B moves left, both into (3, 3).
    #  Whichever has index 0 moves first and takes it; the other is blocked.
    env = make(2)
    if first_is_left:
        start(env, [(3, 2), (3, 4)], [(6, 5)])
        step(env, RIGHT, LEFT)
        assert preds(env) == [(3, 3), (3, 4)]
    else:
        start(env, [(3, 4), (3, 2)], [(6, 5)])
        step(env, LEFT, RIGHT)
        assert preds(env) == [(3, 3), (3, 2)]


def test_two_predators_cannot_swap():
    #  row 3: . . P0 P1 . . .  P0 right, P1 left: P0 finds P1 still there
    #  (blocked), then P1 finds P0 still there (blocked).
    env = make(2)
    start(env, [(3, 2), (3, 3)], [(6, 5)])
    step(env, RIGHT, LEFT)
    assert preds(env) == [(3, 2), (3, 3)]


def test_random_order_gives_both_chain_outcomes():
    #  row 3: . P0 P1 . . . .  both move right. P1 always reaches (3, 3); P0
    #  reaches (3, 2) only when P1 happened to move first.
    env = make(2, move_order="random")
    outcomes = set()
    for seed in range(40):
        start(env, [(3, 1), (3, 2)], [(6, 5)], seed=seed)
        step(env, RIGHT, RIGHT)
        outcomes.add(tuple(preds(env)))
    assert outcomes == {((3, 1), (3, 3)), ((3, 2), (3, 3))}


# -------------------------------------------------------------------------- sensors
# (direction index, unit step) in the rules' order left, right, up, down.
DIRS = [(0, (0, -1)), (1, (0, 1)), (2, (-1, 0)), (3, (1, 0))]
SENSOR_CASES = [(d, k, wrap) for d, _ in DIRS for k in (1, 2) for wrap in (False, True)]


def _offset(d, k, origin, h=7):
    dr, dc = DIRS[d][1]
    return ((origin[0] + dr * k) % h, (origin[1] + dc * k) % h)


@pytest.mark.parametrize(("d", "k", "wrap"), SENSOR_CASES)
def test_predator_bit(d, k, wrap):
    # Observer P0 at (3, 3), or at (0, 0) so that every ray crosses an edge
    # (e.g. left k=2 of (0, 0) is (0, 5), up k=1 is (6, 0)). P1 sits at
    # distance k in direction d; the prey is out of P0's lines.
    # Expected bit: d * 2 + (k - 1); in paper32 the 16 bits repeat at 16..31.
    origin = (0, 0) if wrap else (3, 3)
    other = _offset(d, k, origin)
    prey = (3, 3) if wrap else (6, 6)
    env = make(2)
    obs = start(env, [origin, other], [prey])["predator_0"]
    expected = np.zeros(32, np.float32)
    expected[d * 2 + k - 1] = 1
    expected[16 + d * 2 + k - 1] = 1
    np.testing.assert_array_equal(obs, expected)


@pytest.mark.parametrize(("d", "k", "wrap"), SENSOR_CASES)
def test_prey_bit(d, k, wrap):
    # As above with the prey at distance k in direction d of the only predator.
    # Expected bit: 8 + d * 2 + (k - 1), and again 16 later.
    origin = (0, 0) if wrap else (3, 3)
    env = make(1)
    obs = start(env, [origin], [_offset(d, k, origin)])["predator_0"]
    expected = np.zeros(32, np.float32)
    expected[8 + d * 2 + k - 1] = 1
    expected[24 + d * 2 + k - 1] = 1
    np.testing.assert_array_equal(obs, expected)


def test_sensors16_is_the_first_half_of_paper32():
    #  row 3: . o P1 P0 . . .   from P0: predator left k=1 (bit 0),
    #  prey left k=2 (bit 8 + 1 = 9): no occlusion by P1.
    #  row 5: . . . P2 . . .    predator down k=2 (bit 3 * 2 + 1 = 7).
    cells = [(3, 3), (3, 2), (5, 3)]
    e32 = make(3, observation="paper32")
    e16 = make(3, observation="sensors16")
    o32 = start(e32, cells, [(3, 1)])["predator_0"]
    o16 = start(e16, cells, [(3, 1)])["predator_0"]
    assert o32.shape == (32,) and o16.shape == (16,)
    assert e16.observation_space("predator_0").shape == (16,)
    assert np.flatnonzero(o16).tolist() == [0, 7, 9]
    np.testing.assert_array_equal(o32[:16], o16)
    np.testing.assert_array_equal(o32[16:], o16)


def test_observation_is_symmetric_and_misses_diagonals_and_range_3():
    #      0 1 2 3 4 5 6
    #  2:  . . X . . . .    X (2, 2): diagonal of P0, not sensed
    #  3:  . . . P0 . P1 .  P1 at right k=2 of P0; P0 at left k=2 of P1
    #  4:  . . . . X . .    X (4, 4): diagonal
    #  6:  . . . o . . .    prey down k=3 of P0: out of range (and up k=4)
    env = make(4)
    obs = start(env, [(3, 3), (3, 5), (2, 2), (4, 4)], [(6, 3)])
    assert np.flatnonzero(obs["predator_0"][:16]).tolist() == [1 * 2 + 1]  # right k=2
    assert np.flatnonzero(obs["predator_1"][:16]).tolist() == [0 * 2 + 1]  # left k=2


def test_sensor_range_3_bit_layout():
    # sensor_range=3 on 7 x 7 (the smallest grid for it): 8 * 3 = 24 bits, 48
    # with the copy. P1 at up k=3 of P0 -> bit 2 * 3 + 2 = 8; prey at right
    # k=3 -> bit 12 + 1 * 3 + 2 = 17.
    env = make(2, sensor_range=3)
    obs = start(env, [(3, 3), (0, 3)], [(3, 6)])["predator_0"]
    assert obs.shape == (48,)
    assert np.flatnonzero(obs).tolist() == [8, 17, 24 + 8, 24 + 17]


# ------------------------------------------------------------------------ the prey
def test_prey_moves_left_with_no_predator_in_sight():
    #  P0 at (2, 2) is a diagonal neighbour of the prey (3, 3): not seen, and it
    #  does not block (3, 2). All candidates score 0 -> left.
    env = make(1)
    start(env, [(2, 2)], [(3, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 2)]


def test_prey_range_option_limits_what_it_sees():
    #  row 3: . P0 . o . . .  P0 at left k=2 of the prey.
    #  range 2: sees P0; left (3,2): d=1; right (3,4): d=3; up (2,3): 1+2=3;
    #           down (4,3): 3; stay: 2 -> right (first of the 3s).
    #  range 1: sees nothing -> left.
    env = make(1)
    start(env, [(3, 1)], [(3, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 4)]
    env = make(1, prey_sensor_range=1)
    start(env, [(3, 1)], [(3, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 2)]


def test_prey_maximises_summed_distance_unique_best():
    #      0 1 2 3 4 5 6
    #  1:  . . . P2 . . .
    #  3:  . P0 . o . P1 .
    #  left  (3,2): 1 + 3 + (2+1) = 7
    #  right (3,4): 3 + 1 + 3     = 7
    #  up    (2,3): (1+2) + (1+2) + 1 = 7
    #  down  (4,3): 3 + 3 + 3     = 9   <- best
    #  stay  (3,3): 2 + 2 + 2     = 6
    env = make(3)
    start(env, [(3, 1), (3, 5), (1, 3)], [(3, 3)])
    step(env, EAT, EAT, EAT)
    assert env.prey_positions == [(4, 3)]


def test_prey_tie_right_beats_down():
    #  1:  . . . P1 . . .
    #  3:  . P0 . o . . .
    #  left 1+3=4, right 3+3=6, up 3+1=4, down 3+3=6, stay 4 -> right.
    env = make(2)
    start(env, [(3, 1), (1, 3)], [(3, 3)])
    step(env, EAT, EAT)
    assert env.prey_positions == [(3, 4)]


def test_prey_tie_left_beats_right_and_up():
    #  P0 at down k=2 (5, 3): left 1+2=3, right 3, up 3, down 1, stay 2 -> left.
    env = make(1)
    start(env, [(5, 3)], [(3, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 2)]


def test_prey_tie_up_beats_down():
    #  row 3: . . P0 o P1 . .  left and right blocked.
    #  up (2,3): 2 + 2 = 4, down (4,3): 4, stay 2 -> up.
    env = make(2)
    start(env, [(3, 2), (3, 4)], [(3, 3)])
    step(env, EAT, EAT)
    assert env.prey_positions == [(2, 3)]


def test_prey_uses_toroidal_distance():
    #  The prey at (0, 3), P0 at (5, 3): up k=2 across the top edge.
    #  left (0,2): min(5,2)+1 = 3; right (0,4): 3; up (6,3): 1;
    #  down (1,3): |1-5| = 4 -> min(4, 3) = 3; stay: 2.
    #  Tie of 3 -> left. (Plain Manhattan distance would pick down with 4.)
    env = make(1)
    start(env, [(5, 3)], [(0, 3)])
    step(env, EAT)
    assert env.prey_positions == [(0, 2)]


def test_prey_stays_when_staying_is_strictly_best():
    #      0 1 2 3 4 5 6
    #  2:  . . . o2. . .
    #  3:  . P0. o0o1. .    prey 0 is boxed in by the other prey; it sees P0 at
    #  4:  . . . o3. . .    left k=2. left (3,2): d=1 < stay: d=2 -> stays.
    #  Then in index order (none of them sees P0, which is 3 or more away):
    #  prey 1 (3,4): left is prey 0 -> right (3,5);
    #  prey 2 (2,3): left (2,2); prey 3 (4,3): left (4,2).
    env = make(1, n_prey=4)
    start(env, [(3, 1)], [(3, 3), (3, 4), (2, 3), (4, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 3), (3, 5), (2, 2), (4, 2)]


def test_prey_tie_down_beats_stay():
    #      0 1 2 3 4 5 6
    #  1:  . . . P1. . .
    #  2:  . . . o3. . .
    #  3:  . . o1o0o2. .
    #  5:  . . . P0. . .
    #  Prey 0 sees P1 at up k=2 (through prey 3: no occlusion) and P0 at down
    #  k=2; only down is free: down (4,3): 3 + 1 = 4 = stay: 2 + 2 -> down.
    #  Prey 1 (3,2): nothing in sight (P0/P1 are in column 3) -> left (3,1).
    #  Prey 2 (3,4): nothing in sight; left (3,3) is free now -> (3,3).
    #  Prey 3 (2,3): sees P1 at up k=1; left (2,2): 1+1 = 2, right (2,4): 2,
    #  up blocked, down (3,3) now prey 2; stay: 1 -> left (2,2).
    env = make(2, n_prey=4)
    start(env, [(5, 3), (1, 3)], [(3, 3), (3, 2), (3, 4), (2, 3)])
    step(env, EAT, EAT)
    assert env.prey_positions == [(4, 3), (3, 1), (3, 3), (2, 2)]


def test_prey_order_is_index_order():
    #  row 3: . . o0 o1 . . .  nothing in sight: prey 0 steps left to (3,1)
    #  first, so prey 1 then finds (3,2) free and steps left too.
    #  Swapped (o1 o0): prey 0 at (3,3) finds its left taken -> right (3,4);
    #  then prey 1 steps left to (3,1).
    env = make(1, n_prey=2)
    start(env, [(0, 0)], [(3, 2), (3, 3)])
    step(env, EAT)
    assert env.prey_positions == [(3, 1), (3, 2)]
    start(env, [(0, 0)], [(3, 3), (3, 2)])
    step(env, EAT)
    assert env.prey_positions == [(3, 4), (3, 1)]


def test_prey_stays_when_encircled():
    #  2:  . . . P2. . .
    #  3:  . . P0o P1. .    all four neighbours are predators: it stays, is
    #  4:  . . . P3. . .    encircled, and every predator that EATs gets 1 + 1.
    env = make(4)
    start(env, [(3, 2), (3, 4), (2, 3), (4, 3)], [(3, 3)])
    _, rew, _, _, infos = step(env, EAT, EAT, EAT, EAT)
    assert env.prey_positions == [(3, 3)]
    assert rewards_list(rew) == [2.0, 2.0, 2.0, 2.0]
    assert all(i["encircled"] and i["adjacent"] for i in infos.values())


def test_prey_boxed_by_predators_and_prey_stays_but_is_not_encircled():
    #  2:  . . . P2. . .
    #  3:  . . P0o0P1. .    prey 0's neighbours: 3 predators and prey 1 -> it
    #  4:  . . . o1. . .    stays (prey 0 moves first). Not encircled.
    #  Prey 1 (4,3) sees P2 at up k=2 (through prey 0); left (4,2): 2+1 = 3,
    #  right (4,4): 3, up blocked, down (5,3): 3, stay: 2 -> left (4,2).
    #  Rewards: P0, P1, P2 EAT beside prey 0, which is not encircled: f1 only.
    env = make(3, n_prey=2)
    start(env, [(3, 2), (3, 4), (2, 3)], [(3, 3), (4, 3)])
    _, rew, _, _, infos = step(env, EAT, EAT, EAT)
    assert env.prey_positions == [(3, 3), (4, 2)]
    assert rewards_list(rew) == [1.0, 1.0, 1.0]
    assert not infos["predator_0"]["encircled"]
    assert env.episode_metrics()["captured_steps"] == 0


# ---------------------------------------------------------------- rewards, capture
def test_scripted_episode_rewards_and_metrics():
    """Four predators, one prey, four steps (max_cycles=4), worked by hand.

    start            step 1                 step 2                 step 3 / 4
    2: . . . P2 .    . . . P2 .             . . . P2 .             . . . . .
    3: . . P0 o P1   . . P0 o P1            . . P0 . P1            . . . P2 .
    4: . . . . .     . . . P3 .   (@)       . . . o .              . . P0 o P1 (@)
    5: . . . P3 .    . . . . .              . . . P3 .             . . . P3 .

    step 1: EAT, EAT, EAT, UP. P3 closes the ring; the prey cannot move and is
            encircled. P0..P2 EAT beside it: 1 + 1; P3 moved: 1. Team +7 = 7.
    step 2: EAT, EAT, EAT, DOWN. P3 opens the ring. The prey sees P0, P1, P2 at
            k=1 and P3 at down k=2; only down is free: down (4,3) scores
            2 + 2 + 2 + 1 = 7 > stay 1 + 1 + 1 + 2 = 5 -> (4,3). Only P3 is
            beside it (moved: 1). Team +1 = 8. Not encircled.
    step 3: DOWN, DOWN, DOWN, EAT. P0 -> (4,2), P1 -> (4,4), P2 -> (3,3): the
            ring closes again round (4,3) (a second capture event). The movers
            get 1, P3 EATs: 2. Team +5 = 13.
    step 4: all EAT, still encircled: 4 x 2. Team +8 = 21; truncated.
    Metrics: team_reward 21, captured_steps 3 (steps 1, 3, 4),
    capture_events 2, first_capture_step 1.
    """
    env = make(4, max_cycles=4)
    start(env, [(3, 2), (3, 4), (2, 3), (5, 3)], [(3, 3)])
    script = [
        ((EAT, EAT, EAT, UP), [2, 2, 2, 1], True, [(3, 3)]),
        ((EAT, EAT, EAT, DOWN), [0, 0, 0, 1], False, [(4, 3)]),
        ((DOWN, DOWN, DOWN, EAT), [1, 1, 1, 2], True, [(4, 3)]),
        ((EAT, EAT, EAT, EAT), [2, 2, 2, 2], True, [(4, 3)]),
    ]
    expected_metrics = [(7, 1, 1, 1), (8, 1, 1, 1), (13, 2, 2, 1), (21, 3, 2, 1)]
    for t, ((actions, rew_want, enc, prey), metrics) in enumerate(zip(script, expected_metrics), 1):
        _, rew, term, trunc, infos = step(env, *actions)
        assert rewards_list(rew) == rew_want, f"step {t}"
        assert env.prey_positions == prey, f"step {t}"
        assert all(i["encircled"] == enc for i in infos.values()), f"step {t}"
        assert [infos[a]["adjacent"] for a in env.possible_agents] == [r > 0 for r in rew_want]
        m = env.episode_metrics()
        assert (m["team_reward"], m["captured_steps"], m["capture_events"],
                m["first_capture_step"]) == metrics, f"step {t}"
        assert not any(term.values())
        assert all(trunc.values()) == (t == 4)
    # The last step's infos carry the episode metrics.
    assert infos["predator_0"]["team_reward"] == 21.0
    assert infos["predator_3"]["captured_steps"] == 3
    assert infos["predator_1"]["capture_events"] == 2
    assert infos["predator_2"]["first_capture_step"] == 1
    assert env.agents == []
    assert preds(env) == [(4, 2), (4, 4), (3, 3), (5, 3)]


def test_reward_weights():
    #  The encircled scene of step 1 above with reward_adjacent=0.5 and
    #  reward_eat=3: EATers get 0.5 + 3, the mover 0.5. Team 3 * 3.5 + 0.5 = 11.
    env = make(4, reward_adjacent=0.5, reward_eat=3.0)
    start(env, [(3, 2), (3, 4), (2, 3), (5, 3)], [(3, 3)])
    _, rew, _, _, _ = step(env, EAT, EAT, EAT, UP)
    assert rewards_list(rew) == [3.5, 3.5, 3.5, 0.5]
    assert env.episode_metrics()["team_reward"] == 11.0


def test_encirclement_and_adjacency_across_the_wrap():
    #  The prey at (0, 0); its neighbours (0, 6), (0, 1), (6, 0), (1, 0) are all
    #  across an edge or on it:
    #  0:  o P1 . . . . P0
    #  1:  P3 . . . . . .
    #  6:  P2 . . . . . .
    env = make(4)
    start(env, [(0, 6), (0, 1), (6, 0), (1, 0)], [(0, 0)])
    _, rew, _, _, infos = step(env, EAT, EAT, EAT, EAT)
    assert env.prey_positions == [(0, 0)]
    assert rewards_list(rew) == [2.0, 2.0, 2.0, 2.0]
    assert infos["predator_0"]["encircled"]
    assert env.episode_metrics()["captured_steps"] == 1


def test_f2_needs_eat_not_just_staying_blocked():
    #  The same ring; P0 "moves" right into the prey: blocked, it stays beside
    #  the encircled prey but did not choose EAT -> f1 only.
    env = make(4)
    start(env, [(3, 2), (3, 4), (2, 3), (4, 3)], [(3, 3)])
    _, rew, _, _, _ = step(env, RIGHT, EAT, EAT, EAT)
    assert preds(env)[0] == (3, 2)
    assert rewards_list(rew) == [1.0, 2.0, 2.0, 2.0]


def test_encircled_at_reset_is_not_a_capture_event():
    #  Placed already encircled: the prey never went from free to encircled, so
    #  capture_events stays 0, while captured_steps counts the step.
    env = make(4)
    start(env, [(3, 2), (3, 4), (2, 3), (4, 3)], [(3, 3)])
    step(env, EAT, EAT, EAT, EAT)
    m = env.episode_metrics()
    assert (m["captured_steps"], m["capture_events"], m["first_capture_step"]) == (1, 0, 1)


def test_no_capture_metrics():
    env = make(1, max_cycles=2)
    start(env, [(0, 0)], [(3, 3)])
    step(env, EAT)
    _, _, _, _, infos = step(env, EAT)
    assert infos["predator_0"]["team_reward"] == 0.0
    assert infos["predator_0"]["captured_steps"] == 0
    assert infos["predator_0"]["capture_events"] == 0
    assert infos["predator_0"]["first_capture_step"] == -1


# ----------------------------------------------------------------------- episode end
def test_truncation_after_exactly_max_cycles():
    env = make(2, max_cycles=3)
    start(env, [(0, 0), (0, 3)], [(3, 3)])
    for t in range(1, 4):
        _, _, term, trunc, infos = step(env, LEFT, DOWN)
        assert all(v == (t == 3) for v in trunc.values())
        assert not any(term.values())
        assert "team_reward" in infos["predator_0"]  # the metrics at every step, not only the last
        assert env.agents == ([] if t == 3 else env.possible_agents)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        step(env, EAT, EAT)


def test_end_on_capture_terminates_at_the_first_capture():
    #  Step 1 of the scripted episode: P3 closes the ring -> terminated.
    env = make(4, end_on_capture=True)
    start(env, [(3, 2), (3, 4), (2, 3), (5, 3)], [(3, 3)])
    _, _, term, trunc, infos = step(env, EAT, EAT, EAT, UP)
    assert all(term.values()) and not any(trunc.values())
    assert env.agents == []
    assert infos["predator_0"]["first_capture_step"] == 1
    assert infos["predator_0"]["team_reward"] == 7.0


def test_end_on_capture_at_the_last_step_is_termination_not_truncation():
    #  max_cycles=2. Start as in the scripted episode.
    #  step 1: all EAT. The prey flees down to (4,3) (7 > 5, as in step 2 of
    #          the scripted episode); P3 at (5,3) is beside it: rewards 0,0,0,1.
    #  step 2: DOWN, DOWN, DOWN, EAT closes the ring round (4,3) at the last
    #          step: terminated (capture) wins over truncated.
    env = make(4, end_on_capture=True, max_cycles=2)
    start(env, [(3, 2), (3, 4), (2, 3), (5, 3)], [(3, 3)])
    _, rew, term, trunc, _ = step(env, EAT, EAT, EAT, EAT)
    assert env.prey_positions == [(4, 3)]
    assert rewards_list(rew) == [0.0, 0.0, 0.0, 1.0]
    assert not any(term.values()) and not any(trunc.values())
    _, rew, term, trunc, infos = step(env, DOWN, DOWN, DOWN, EAT)
    assert rewards_list(rew) == [1.0, 1.0, 1.0, 2.0]
    assert all(term.values()) and not any(trunc.values())
    assert infos["predator_0"]["first_capture_step"] == 2
