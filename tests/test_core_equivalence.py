"""The ParallelEnv is world 0 of the batched core; runs are deterministic.

- ParallelEnv vs BatchedPursuit with B > 1 (same seed, same actions for world
  0, ``move_order="random"``): identical observations, rewards, positions,
  capture status and metrics at every step, over several auto-reset episodes.
- A world's trajectory depends only on ``(seed, world index)``, not on B.
- Same seed, same trajectory; ``reset(seed=None)`` after a seeded reset
  continues the generator deterministically.
- ``step(inplace=False)`` leaves the input state untouched; a copied state
  replays identically.
"""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import BatchedPursuit, PursuitConfig

CONFIGS = [
    PursuitConfig(),  # the paper's 10 x 10, 20 predators, random order
    PursuitConfig(grid_size=(6, 8), n_predators=12, n_prey=2, max_cycles=7,
                  observation="sensors16", prey_sensor_range=1),
    PursuitConfig(grid_size=5, n_predators=18, n_prey=1, max_cycles=9),  # crowded: captures
]


def trajectory(env, actions_per_step, episodes, seed):
    """Play ``episodes`` episodes; only the first reset is seeded."""
    frames = []
    it = iter(actions_per_step)
    for e in range(episodes):
        obs, _ = env.reset(seed=seed if e == 0 else None)
        frames.append(("reset", {a: o.copy() for a, o in obs.items()}, env.prey_positions))
        while env.agents:
            acts = next(it)
            obs, rew, term, trunc, infos = env.step(dict(zip(env.agents, acts)))
            frames.append((obs, rew, term, trunc, infos, env.predator_positions,
                           env.prey_positions))
    return frames


def assert_frames_equal(f1, f2):
    assert len(f1) == len(f2)
    for a, b in zip(f1, f2):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            if isinstance(x, dict):
                assert x.keys() == y.keys()
                for k in x:
                    np.testing.assert_array_equal(np.asarray(x[k]), np.asarray(y[k]))
            else:
                assert x == y


@pytest.mark.parametrize("cfg", CONFIGS)
def test_parallel_env_is_world_0_of_the_batch(cfg):
    n_worlds, episodes, seed = 5, 4, 123
    env = pursuit_env.parallel_env(config=cfg)
    core = BatchedPursuit(cfg)
    rng = np.random.default_rng(7)
    obs, _ = env.reset(seed=seed)
    state = core.reset(seed=seed, n_worlds=n_worlds)
    captures = 0
    for episode in range(episodes):
        if episode:
            obs, _ = env.reset()  # seed=None continues world 0's generator
            core.reset_done(state, np.ones(n_worlds, np.bool_))
        batch_obs = core.observe(state)
        np.testing.assert_array_equal(np.stack([obs[a] for a in env.possible_agents]), batch_obs[0])
        for t in range(1, cfg.max_cycles + 1):
            actions = rng.integers(0, 5, (n_worlds, cfg.n_predators))
            obs, rew, term, trunc, infos = env.step(dict(zip(env.agents, actions[0].tolist())))
            state, out = core.step(state, actions, inplace=True)
            batch_obs = core.observe(state)
            np.testing.assert_array_equal(np.stack([obs[a] for a in env.possible_agents]),
                                          batch_obs[0])
            assert [rew[a] for a in env.possible_agents] == out.rewards[0].tolist()
            assert [infos[a]["adjacent"] for a in env.possible_agents] == out.adjacent[0].tolist()
            assert all(i["encircled"] == bool(out.encircled[0].any()) for i in infos.values())
            assert [env.predator_positions[a] for a in env.possible_agents] == [
                tuple(p) for p in state.predators[0].tolist()]
            assert env.prey_positions == [tuple(p) for p in state.prey[0].tolist()]
            np.testing.assert_array_equal(env.world.grid[0], state.grid[0])
            m_core = {k: v[0].item() for k, v in core.metrics(state).items()}
            assert env.episode_metrics() == m_core
            assert all(v == bool(out.truncated[0]) for v in trunc.values())
            assert all(v == bool(out.terminated[0]) for v in term.values())
            assert bool(out.truncated.all()) == (t == cfg.max_cycles)
            captures += int(out.encircled[0].any())
        assert env.agents == []
        assert infos["predator_0"]["team_reward"] == state.team_reward[0]
    if cfg.grid_size == 5:
        assert captures > 0, "the crowded config should see some captures"


def test_world_depends_only_on_seed_and_index():
    cfg = PursuitConfig(grid_size=7, n_predators=10, max_cycles=6)
    core = BatchedPursuit(cfg)
    big = core.reset(seed=9, n_worlds=6)
    singles = [core.reset(seed=9, n_worlds=1, world_offset=b) for b in range(6)]
    rng = np.random.default_rng(0)
    for _ in range(cfg.max_cycles):
        actions = rng.integers(0, 5, (6, cfg.n_predators))
        big, out = core.step(big, actions)
        for b in range(6):
            singles[b], o1 = core.step(singles[b], actions[b : b + 1])
            np.testing.assert_array_equal(o1.rewards[0], out.rewards[b])
    for b in range(6):
        for f in ("predators", "prey", "grid", "rng", "team_reward", "captured_steps"):
            np.testing.assert_array_equal(getattr(singles[b], f)[0], getattr(big, f)[b])
    # Different worlds are different placements.
    assert len({big.predators[b].tobytes() for b in range(6)}) == 6


def test_same_seed_same_trajectory_and_unseeded_reset_continues():
    cfg = PursuitConfig(grid_size=6, n_predators=10, max_cycles=5)
    actions = np.random.default_rng(1).integers(0, 5, (60, cfg.n_predators)).tolist()
    run = lambda: trajectory(pursuit_env.parallel_env(config=cfg), actions, 3, seed=42)  # noqa: E731
    a, b = run(), run()
    assert_frames_equal(a, b)
    # Episodes 2 and 3 (reset(seed=None)) are new placements, not a replay of 1.
    resets = [f for f in a if f[0] == "reset"]
    assert len(resets) == 3
    assert resets[0][2] != resets[1][2] or resets[1][2] != resets[2][2]
    # A different seed gives a different run.
    c = trajectory(pursuit_env.parallel_env(config=cfg), actions, 3, seed=43)
    with pytest.raises(AssertionError):
        assert_frames_equal(a, c)


def test_reseeding_restarts_the_sequence():
    env = pursuit_env.parallel_env(grid_size=7, n_predators=8)
    env.reset(seed=5)
    first = env.predator_positions
    env.reset()
    assert env.predator_positions != first
    env.reset(seed=5)
    assert env.predator_positions == first


def test_random_order_is_seeded():
    # Two predators in a chain both moving right: which one gets through depends
    # on the drawn order, which must be the same for the same seed.
    def outcome(seed):
        env = pursuit_env.parallel_env(grid_size=7, n_predators=2, move_order="random")
        env.reset(seed=seed, options={"predators": [[3, 1], [3, 2]], "prey": [[6, 5]]})
        env.step({"predator_0": 2, "predator_1": 2})
        return env.predator_positions["predator_0"]

    outcomes = [outcome(s) for s in range(30)]
    assert outcomes == [outcome(s) for s in range(30)]
    assert len(set(outcomes)) == 2


def test_step_not_inplace_leaves_state_and_copy_replays():
    core = BatchedPursuit(grid_size=7, n_predators=10)
    s0 = core.reset(seed=3, n_worlds=4)
    snapshot = s0.copy()
    actions = np.random.default_rng(0).integers(0, 5, (4, 10))
    s1, out1 = core.step(s0, actions)
    for f in ("predators", "prey", "grid", "rng", "t", "team_reward"):
        np.testing.assert_array_equal(getattr(s0, f), getattr(snapshot, f))
    s2, out2 = core.step(snapshot.copy(), actions, inplace=True)
    for f in ("predators", "prey", "grid", "rng", "t", "team_reward", "captured_steps"):
        np.testing.assert_array_equal(getattr(s1, f), getattr(s2, f))
    np.testing.assert_array_equal(out1.rewards, out2.rewards)
    # world(b) is a batch of one that steps like world b.
    w2 = s0.world(2)
    w2, o = core.step(w2, actions[2:3])
    np.testing.assert_array_equal(w2.predators[0], s1.predators[2])
    np.testing.assert_array_equal(o.rewards[0], out1.rewards[2])


def test_gym_view_is_seeded():
    import gymnasium

    def run(seed):
        env = gymnasium.make("pursuit_env/Pursuit-v0", grid_size=7, n_predators=6).unwrapped
        obs, _ = env.reset(seed=seed)
        out = [np.append(obs, 0.0)]
        for a in [0, 1, 2, 3, 4] * 3:
            obs, r, term, trunc, _ = env.step(a)
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.stack(out)

    np.testing.assert_array_equal(run(4), run(4))


def test_threaded_and_single_thread_kernels_agree():
    # Batches of at least parallel_min_worlds use the threaded kernels, smaller
    # ones the single-thread ones; both, and any thread count, give one result.
    import numba

    cfg = PursuitConfig(grid_size=6, n_predators=12, n_prey=2, max_cycles=6)
    actions = np.random.default_rng(2).integers(0, 5, (12, 40, cfg.n_predators))

    def run(min_worlds, threads):
        core = BatchedPursuit(cfg)
        core.parallel_min_worlds = min_worlds
        before = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            state = core.reset(seed=8, n_worlds=40)
            frames = []
            for a in actions:
                state, out = core.step(state, a, inplace=True)
                frames += [core.observe(state), out.rewards, out.encircled, state.predators.copy(),
                           state.prey.copy(), state.team_reward.copy()]
                core.reset_done(state, out.truncated)
            return frames
        finally:
            numba.set_num_threads(before)

    ref = run(1, numba.config.NUMBA_NUM_THREADS)
    for min_worlds, threads in ((10**9, 1), (1, 1)):
        for x, y in zip(ref, run(min_worlds, threads)):
            np.testing.assert_array_equal(x, y)


def test_trusted_paths_match_the_checked_ones():
    """observe / step / reset_done with ``validate=False`` (the envs' loop on their own
    state) give exactly what the checked calls give."""
    core = BatchedPursuit(PursuitConfig())
    a, b = core.reset(seed=5, n_worlds=8), core.reset(seed=5, n_worlds=8)
    acts = np.random.default_rng(1).integers(0, 5, (45, 8, 20))
    for k in range(45):
        np.testing.assert_array_equal(core.observe(a), core.observe(b, validate=False))
        core.step(a, acts[k], inplace=True)
        core.step(b, acts[k], inplace=True, validate=False)
        core.reset_done(a, a.t >= 20)
        core.reset_done(b, b.t >= 20, validate=False)
        for f in ("grid", "predators", "prey", "rng", "t", "team_reward", "prey_memory"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
