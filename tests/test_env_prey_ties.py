"""Prey tie-breaking: the paper's fixed priority (``prey_policy="paper"``) versus uniform
tie-breaking (``"random_ties"``), and the deprecated ``prey_ties`` alias of the two."""

import collections

import pytest

import pursuit_env


def first_prey_move(prey_policy, seed):
    # One predator far away (out of the prey's sight); the prey at (3, 3) of a 7x7
    # torus sees nothing, so all five candidates (4 moves + stay) tie at score 0.
    env = pursuit_env.parallel_env(grid_size=7, n_predators=1, prey_policy=prey_policy)
    env.reset(seed=seed, options={"predators": [[0, 0]], "prey": [[3, 3]]})
    env.step({"predator_0": 0})
    return env.prey_positions[0]


def test_priority_prey_moves_left_when_unthreatened():
    assert {first_prey_move("paper", s) for s in range(20)} == {(3, 2)}


def test_random_prey_picks_uniformly_among_tied_moves():
    counts = collections.Counter(first_prey_move("random_ties", s) for s in range(1000))
    assert set(counts) == {(3, 2), (3, 4), (2, 3), (4, 3), (3, 3)}
    assert all(150 < c < 250 for c in counts.values()), counts


def test_random_prey_still_flees():
    # Predator (3, 2) directly left of the prey (3, 3); left is blocked.
    # Distances to the predator: right (3, 4) 2, up (2, 3) 2, down (4, 3) 2, stay 1.
    # A three-way tie among right, up, down: the prey never stays.
    seen = set()
    for s in range(200):
        env = pursuit_env.parallel_env(grid_size=7, n_predators=1, prey_policy="random_ties")
        env.reset(seed=s, options={"predators": [[3, 2]], "prey": [[3, 3]]})
        env.step({"predator_0": 0})
        seen.add(env.prey_positions[0])
    assert seen == {(3, 4), (2, 3), (4, 3)}


@pytest.mark.parametrize("ties, policy", [("priority", "paper"), ("random", "random_ties")])
def test_deprecated_prey_ties_warns_once_and_means_its_policy(ties, policy):
    with pytest.warns(DeprecationWarning, match="prey_ties is deprecated") as caught:
        env = pursuit_env.parallel_env(grid_size=7, n_predators=1, prey_ties=ties)
    assert len([w for w in caught if w.category is DeprecationWarning]) == 1
    assert env.config.prey_policy == policy
    assert env.config == pursuit_env.PursuitConfig(grid_size=7, n_predators=1, prey_policy=policy)


def test_bad_prey_ties():
    with pytest.raises(ValueError, match="prey_ties"):
        pursuit_env.parallel_env(prey_ties="left")
