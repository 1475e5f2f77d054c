"""Hand-worked scenarios for every prey policy (``pursuit_env.prey``), on the batched core.

Predators always EAT here (they never move), so every change of the world
is the prey's.
"""

from __future__ import annotations

import numpy as np
import pytest

from pursuit_env import BatchedPursuit, PursuitConfig
from pursuit_env.config import PREY_POLICIES
from pursuit_env.geometry import DC, DR

LEFT, RIGHT, UP, DOWN, STAY = 0, 1, 2, 3, 4


def core(policy: str, n_predators: int = 1, **kw) -> BatchedPursuit:
    return BatchedPursuit(PursuitConfig(prey_policy=policy, n_predators=n_predators, **kw))


def step_eat(c: BatchedPursuit, state):
    return c.step(state, np.zeros((state.n_worlds, c.config.n_predators), np.int64))[0]


def moves(c: BatchedPursuit, predators, prey, worlds: int = 2000, seed: int = 1) -> np.ndarray:
    """Where the prey went after one step, in every world: 0..3 a direction, 4 stayed."""
    s = c.reset(seed=seed, n_worlds=worlds, predators=predators, prey=prey)
    before = s.prey[:, 0].copy()
    s = step_eat(c, s)
    delta = (s.prey[:, 0] - before + 1) % 10 - 1  # -1, 0, 1 on a 10 x 10 torus
    out = np.full(worlds, STAY)
    for d in range(4):
        out[(delta[:, 0] == DR[d]) & (delta[:, 1] == DC[d])] = d
    return out


def test_every_policy_is_listed():
    assert PREY_POLICIES == ("paper", "random_ties", "random_walk", "linear", "stationary")


def test_paper_prey_unseen_moves_left_always():
    # The predator at (0, 0) is out of sight of the prey at (5, 5): all candidates tie,
    # the fixed priority picks left.
    assert (moves(core("paper"), [[0, 0]], [[5, 5]], worlds=50) == LEFT).all()


def test_paper_prey_flees_from_a_predator_on_its_left():
    # Predator two to the left: left scores 1, right 3, up / down 3, stay 2 ->
    # right wins the tie with up and down by priority.
    assert (moves(core("paper"), [[5, 3]], [[5, 5]], worlds=50) == RIGHT).all()


def test_random_ties_prey_unseen_is_uniform_over_five_candidates():
    m = moves(core("random_ties"), [[0, 0]], [[5, 5]])
    share = np.bincount(m, minlength=5) / len(m)
    assert share == pytest.approx([0.2] * 5, abs=0.04)


def test_random_ties_prey_still_flees():
    # Predator two to the left: right, up and down tie at 3 (stay 2, left 1).
    m = moves(core("random_ties"), [[5, 3]], [[5, 5]])
    share = np.bincount(m, minlength=5) / len(m)
    assert share[[LEFT, STAY]].sum() == 0
    assert share[[RIGHT, UP, DOWN]] == pytest.approx([1 / 3] * 3, abs=0.05)


def test_random_walk_is_uniform_over_free_neighbours_and_staying():
    # A predator right of the prey blocks that move; the others and staying are equally likely.
    m = moves(core("random_walk"), [[5, 6]], [[5, 5]])
    share = np.bincount(m, minlength=5) / len(m)
    assert share[RIGHT] == 0
    assert share[[LEFT, UP, DOWN, STAY]] == pytest.approx([0.25] * 4, abs=0.04)


def test_random_walk_boxed_in_stays():
    c = core("random_walk", n_predators=4)
    m = moves(c, [[5, 4], [5, 6], [4, 5], [6, 5]], [[5, 5]], worlds=200)
    assert (m == STAY).all()


def test_linear_prey_keeps_its_heading_then_turns_when_blocked():
    c = core("linear", n_predators=1)
    s = c.reset(seed=3, n_worlds=400, predators=[[0, 0]], prey=[[5, 5]])
    heading = s.prey_memory[:, 0].copy()
    assert set(np.unique(heading)) == {0, 1, 2, 3}  # drawn at placement
    start = s.prey[:, 0].copy()
    for k in range(1, 4):  # three free steps straight ahead (the predator is far)
        s = step_eat(c, s)
        expect = (start + k * np.stack([DR[heading], DC[heading]], axis=1)) % 10
        assert (s.prey[:, 0] == expect).all()
        assert (s.prey_memory[:, 0] == heading).all()
    # Blocked: a predator right in front of a prey heading left.
    c = core("linear", n_predators=1)
    s = c.reset(seed=0, n_worlds=400, predators=[[5, 4]], prey=[[5, 5]])
    s.prey_memory[:, 0] = LEFT
    s = step_eat(c, s)
    new = s.prey_memory[:, 0]
    assert (new != LEFT).all() and set(np.unique(new)) == {RIGHT, UP, DOWN}
    moved = (s.prey[:, 0] - np.array([5, 5]) + 1) % 10 - 1
    assert (moved == np.stack([DR[new], DC[new]], axis=1)).all()


def test_linear_prey_boxed_in_stays_and_keeps_its_heading():
    c = core("linear", n_predators=4)
    s = c.reset(seed=0, n_worlds=50, predators=[[5, 4], [5, 6], [4, 5], [6, 5]], prey=[[5, 5]])
    h = s.prey_memory.copy()
    s = step_eat(c, s)
    assert (s.prey[:, 0] == [5, 5]).all() and (s.prey_memory == h).all()
    assert s.encircled.all()


def test_stationary_prey_never_moves():
    c = core("stationary", n_predators=3)
    s = c.reset(seed=0, n_worlds=20, predators=[[5, 4], [5, 6], [4, 5]], prey=[[5, 5]])
    for _ in range(5):
        s = step_eat(c, s)
    assert (s.prey[:, 0] == [5, 5]).all()


@pytest.mark.parametrize("policy", ["paper", "random_ties", "random_walk", "linear", "stationary"])
def test_each_policy_keeps_one_agent_per_cell_and_is_deterministic(policy):
    c = core(policy, n_predators=20, n_prey=2)
    runs = []
    for _ in range(2):
        s = c.reset(seed=9, n_worlds=64)
        rng = np.random.default_rng(0)
        for _ in range(20):
            s, _ = c.step(s, rng.integers(0, 5, (64, 20)))
            cells = np.concatenate([s.predators, s.prey], axis=1)
            flat = cells[..., 0] * 10 + cells[..., 1]
            assert all(len(set(row)) == 22 for row in flat.tolist())
            assert ((s.grid == 2).sum(axis=(1, 2)) == 2).all()
        runs.append(s.prey.copy())
    assert (runs[0] == runs[1]).all()


def test_prey_ties_is_a_deprecated_alias():
    with pytest.warns(DeprecationWarning):
        cfg = PursuitConfig(prey_ties="random")
    assert cfg.prey_policy == "random_ties" and cfg == PursuitConfig(prey_policy="random_ties")
    assert "prey_ties" not in cfg.to_dict()
    assert PursuitConfig.from_dict({"prey_ties": "priority"}).prey_policy == "paper"
    with pytest.raises(ValueError, match="prey_policy must be one of"):
        PursuitConfig(prey_policy="teleport")
    with pytest.raises(ValueError, match="contradicts"), pytest.warns(DeprecationWarning):
        PursuitConfig(prey_ties="random", prey_policy="linear")
