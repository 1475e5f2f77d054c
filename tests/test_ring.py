"""pursuit_env.ring: the roles of a held ring's robots, on a hand-built ring and end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pursuit.cli import main
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit
from pursuit_env.ring import PUSH_ACTION, RingCounter, ring_roles, ring_summary


def _ring_state(t: int):
    """One 10x10 world: the prey at (5, 5), predators on its four sides, the rest far away."""
    state = BatchedPursuit().reset(seed=0, n_worlds=1)
    sides = [(5, 4), (5, 6), (4, 5), (6, 5)]  # left, right, up, down of the prey
    rest = [(0, c) for c in range(10)] + [(9, c) for c in range(6)]
    state.predators[0] = np.array(sides + rest)
    state.prey[0, 0] = (5, 5)
    state.encircled[0, 0] = True
    state.t[0] = t
    return state


def test_hand_built_ring_counts_eat_push_and_other():
    config = PursuitConfig()
    counter = RingCounter(config)
    actions = np.zeros((1, 20), np.int64)
    # left side EATs; right side moves left (into the prey: a push); the upper one moves
    # down (a push); the lower one moves right (into ... anything else: "other")
    actions[0, :4] = [0, 1, 4, 2]
    played = np.ones(1, np.bool_)
    counter(actions, _ring_state(1), played)  # the closing step: not a held ring yet
    assert counter.ring_steps == 0
    counter(actions, _ring_state(2), played)  # encircled on the same cell before and after
    assert counter.ring_steps == 1 and counter.counts == {"eat": 1, "push": 2, "other": 1}
    s = ring_summary(counter, config, episodes=1)
    assert s["ring_robot_steps"] == 4 and s["eat"] == 0.25 and s["push"] == 0.5
    assert s["pushers_per_ring"] == 3.0 and s["eat_reward_lost"] == 3 * config.reward_eat
    # a world that did not play the step (ended on capture) counts nothing
    counter(actions, _ring_state(3), np.zeros(1, np.bool_))
    assert counter.ring_steps == 1


def test_push_actions_aim_at_the_prey():
    from pursuit_env.geometry import geometry

    g = geometry((10, 10), 2, 2)
    prey = 5 * 10 + 5
    for d in range(4):
        assert g.target[g.nbr[prey, d], PUSH_ACTION[d]] == prey


def test_a_scripted_ring_eats_and_the_shares_add_up():
    from pursuit.teams import resolve

    team = resolve("distributed:nearest", PursuitConfig(), seed=777)
    r = ring_roles(team.policy, team.config, episodes=40, seed=777)
    assert r["ring_robot_steps"] > 0 and r["ring_robot_steps"] % 4 == 0
    assert r["eat"] + r["push"] + r["other"] == pytest.approx(1.0)
    assert r["eat"] == 1.0 and r["eat_reward_lost"] == 0.0  # the protocol EATs on every side


def test_pursuit_eval_ring_json(capsys):
    assert main(["eval", "distributed:nearest", "--episodes", "20", "--ring", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ring"]["episodes"] == 20 and out["ring"]["eat"] == 1.0
    assert main(["eval", "greedy", "--episodes", "20", "--ring"]) == 0
    assert "held rings:" in capsys.readouterr().out
