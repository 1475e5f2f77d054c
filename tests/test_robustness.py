"""Robustness to frozen robots, measured on hand-made teams."""

import numpy as np
import pytest

from evolution.experiments.robustness import frozen_masks, measure, scripted_team
from evolution.network import NetworkSpec, encode_genome
from pursuit_env.config import PursuitConfig

ENV = PursuitConfig()
# Hand-made genomes are written for the ignore mapping; pin it (the defaults may change).
EAT_SPEC = NetworkSpec(mapping="ignore", bias=True)


def test_frozen_masks_have_exactly_k_robots_and_are_reproducible():
    for k in (0, 1, 5, 20):
        m = frozen_masks(k, 50, 20, seed=3)
        assert m.shape == (50, 20)
        assert (m.sum(axis=1) == k).all()
        np.testing.assert_array_equal(m, frozen_masks(k, 50, 20, seed=3))
    m = frozen_masks(3, 50, 20, seed=3)
    assert len({row.tobytes() for row in m}) > 40  # chosen afresh per episode
    with pytest.raises(ValueError):
        frozen_masks(21, 5, 20, 0)


def test_a_team_that_always_eats_does_not_care_which_robots_are_frozen():
    spec = EAT_SPEC
    eat = encode_genome([(58, 53, 31)], spec.n_descriptors)[None]  # bias -> EAT
    res = measure(eat, ENV, spec, ks=(0, 1, 3, 5), episodes=60, seed=1)
    for j in range(1, 4):
        np.testing.assert_array_equal(res.team_reward[j], res.team_reward[0])
        np.testing.assert_array_equal(res.captured[j], res.captured[0])


def test_freezing_every_robot_of_a_capturing_team_leaves_a_still_team():
    spec = EAT_SPEC
    eat = encode_genome([(58, 53, 31)], spec.n_descriptors)[None]
    team = scripted_team(spec)
    res = measure(team, ENV, spec, ks=(0, 5, 20), episodes=300, seed=2)
    still = measure(eat, ENV, spec, ks=(0,), episodes=300, seed=2)
    # all 20 frozen == a team that never moves, episode by episode
    np.testing.assert_array_equal(res.team_reward[2], still.team_reward[0])
    np.testing.assert_array_equal(res.captured_steps[2], still.captured_steps[0])
    # the hand-made chaser captures in a good share of episodes; frozen, far fewer
    assert res.captured[0].mean() > 0.25
    assert res.captured[0].mean() > res.captured[2].mean() + 0.15
    assert res.team_reward[0].mean() > res.team_reward[1].mean() > res.team_reward[2].mean()


def test_one_genome_per_robot_team():
    spec = NetworkSpec()
    team = np.repeat(scripted_team(spec), ENV.n_predators, axis=0)
    a = measure(team, ENV, spec, ks=(0, 2), episodes=40, seed=4)
    b = measure(scripted_team(spec), ENV, spec, ks=(0, 2), episodes=40, seed=4)
    np.testing.assert_array_equal(a.team_reward, b.team_reward)
    with pytest.raises(ValueError):
        measure(team[:3], ENV, spec)


def test_scripted_team_is_the_same_network_under_either_mapping():
    from evolution.network import decode

    mats = []
    for mapping in ("ignore", "modulo"):
        spec = NetworkSpec(mapping=mapping, bias=False)
        mats.append(decode(scripted_team(spec), spec).matrix(0))
    np.testing.assert_array_equal(mats[0], mats[1])
    assert (mats[0] != 0).sum() == 8
