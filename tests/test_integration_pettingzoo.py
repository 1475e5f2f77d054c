"""PettingZoo's own wrappers and tools on the ParallelEnv / AEC env, plus the
API details every client relies on: ``np_random``, the same info keys from
reset on, numpy-integer actions on the fast path, pickling and deep copies."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pettingzoo
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.utils import wrappers

import pursuit_env
from pursuit_env.parallel import INFO_KEYS

SMALL = dict(grid_size=7, n_predators=6, max_cycles=8)

#: The frame-skip, sticky-action, clip-reward and NaN wrappers came with pettingzoo 1.28
#: (AgileRL's venv pins 1.26.1, which this package also accepts).
WRAPPERS_SINCE = "1.28"


def wrapper(name: str) -> type:
    """``pettingzoo.utils.wrappers.<name>``, or skip the test where this pettingzoo lacks it."""
    cls = getattr(wrappers, name, None)
    if cls is None:
        pytest.skip(f"pettingzoo {pettingzoo.__version__} has no wrappers.{name} "
                    f"(it needs pettingzoo >= {WRAPPERS_SINCE})")
    return cls


def test_a_missing_wrapper_skips_with_its_reason(monkeypatch):
    monkeypatch.delattr(wrappers, "FrameSkipParallelV1", raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"no wrappers\.FrameSkipParallelV1 \(it needs "
                                                    r"pettingzoo >= 1\.28\)"):
        wrapper("FrameSkipParallelV1")


def _episode(env, seed: int, actions_seed: int = 0) -> list:
    """Play one episode with seeded random actions; the trajectory as plain lists."""
    rng = np.random.default_rng(actions_seed)
    obs, infos = env.reset(seed=seed)
    traj = [sorted((a, o.tolist()) for a, o in obs.items())]
    while env.agents:
        acts = {a: int(rng.integers(5)) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        traj.append((sorted((a, o.tolist()) for a, o in obs.items()), sorted(rew.items()),
                     sorted(infos.items())))
    return traj


def test_np_random_is_seeded_by_reset():
    a, b = pursuit_env.parallel_env(**SMALL), pursuit_env.parallel_env(**SMALL)
    a.reset(seed=5)
    b.reset(seed=5)
    assert isinstance(a.np_random, np.random.Generator)
    assert a.np_random_seed == 5
    assert a.np_random.integers(0, 2**31, 4).tolist() == b.np_random.integers(0, 2**31, 4).tolist()
    b.reset(seed=6)
    assert a.np_random.integers(0, 2**31, 4).tolist() != b.np_random.integers(0, 2**31, 4).tolist()
    # without a seed the generator continues rather than being re-seeded
    g = a.np_random
    a.reset()
    assert a.np_random is g


def test_np_random_exists_before_reset():
    env = pursuit_env.parallel_env(**SMALL)
    assert isinstance(env.np_random, np.random.Generator)


def test_pettingzoo_frame_skip_with_a_random_range():
    def run(seed: int) -> tuple[int, list[float]]:
        env = wrapper("FrameSkipParallelV1")(pursuit_env.parallel_env(**SMALL), num_frames=(1, 3))
        env.reset(seed=seed)
        calls, totals = 0, []
        while env.agents:
            _, rew, _, trunc, infos = env.step({a: 0 for a in env.agents})
            calls += 1
            totals.append(sum(rew.values()))
        assert all(trunc.values())
        assert set(infos["predator_0"]) == set(INFO_KEYS)
        return calls, totals

    calls, totals = run(3)
    assert 8 / 3 <= calls <= 8  # 8 steps taken 1..3 at a time
    assert run(3) == (calls, totals)  # seeded through reset


def test_pettingzoo_aec_frame_skip_and_wrappers_run():
    env = wrapper("FrameSkipV1")(pursuit_env.env(**SMALL), num_frames=2)
    env.reset(seed=0)
    for _agent in env.agent_iter(max_iter=200):
        obs, rew, term, trunc, info = env.last()
        env.step(None if term or trunc else 1)
        assert set(info) == set(INFO_KEYS)
    assert not env.agents


@pytest.mark.parametrize("wrap", [
    lambda e: wrapper("StickyActionParallelV1")(e, repeat_action_probability=0.25),
    lambda e: wrapper("ClipRewardParallelV1")(e, min_reward=0.0, max_reward=1.0),
    lambda e: wrapper("NanRandomParallelV1")(e),
    lambda e: wrapper("MultiEpisodeParallelEnv")(e, num_episodes=2),
], ids=["sticky", "clip_reward", "nan_random", "multi_episode"])
def test_pettingzoo_parallel_wrappers_play_whole_episodes(wrap):
    env = wrap(pursuit_env.parallel_env(**SMALL))
    obs, infos = env.reset(seed=1)
    steps = 0
    while env.agents and steps < 100:
        obs, rew, term, trunc, infos = env.step({a: 2 for a in env.agents})
        steps += 1
        for i in infos.values():
            assert set(i) == set(INFO_KEYS)
    assert not env.agents


def test_performance_benchmark_runs(capsys):
    from pettingzoo.test import performance_benchmark

    performance_benchmark(pursuit_env.env(**SMALL))
    assert "turns per second" in capsys.readouterr().out.lower()


def test_info_keys_at_reset_equal_those_of_every_step():
    env = pursuit_env.parallel_env(**SMALL)
    _, infos = env.reset(seed=0)
    assert all(tuple(i) == INFO_KEYS for i in infos.values())
    assert all(i["team_reward"] == 0.0 and i["captured_steps"] == 0 and i["capture_events"] == 0
               and i["first_capture_step"] == -1 for i in infos.values())
    while env.agents:
        _, _, _, _, infos = env.step({a: 0 for a in env.agents})
        assert all(tuple(i) == INFO_KEYS for i in infos.values())
    assert infos["predator_0"]["team_reward"] == pytest.approx(env.episode_metrics()["team_reward"])


def test_infos_at_reset_describe_the_placement():
    # predator_0 at (1, 2) right of the prey at (1, 1); predators on all four
    # sides: encircled from the start. predator_4 far away.
    env = pursuit_env.parallel_env(grid_size=7, n_predators=5, n_prey=1)
    _, infos = env.reset(seed=0, options={"predators": [[1, 2], [1, 0], [0, 1], [2, 1], [5, 5]],
                                          "prey": [[1, 1]]})
    assert [infos[f"predator_{i}"]["adjacent"] for i in range(5)] == [True] * 4 + [False]
    assert all(i["encircled"] for i in infos.values())
    assert all(i["first_capture_step"] == -1 for i in infos.values())


def _adjacent_oracle(world) -> list[bool]:
    """Per predator: a prey on one of its four torus neighbours (loops, no numpy tricks)."""
    h, w = world.grid.shape[1:]
    prey = {(int(r), int(c)) for r, c in world.prey[0]}
    return [any(((r + dr) % h, (c + dc) % w) in prey for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)))
            for r, c in world.predators[0].tolist()]


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), actions_seed=st.integers(0, 2**31))
def test_adjacent_and_first_capture_at_reset_and_every_step(seed, actions_seed):
    """``adjacent`` equals the neighbourhood test at reset and after every step,
    and ``first_capture_step`` stays -1 exactly until ``captured_steps`` > 0."""
    env = pursuit_env.parallel_env(**SMALL)
    rng = np.random.default_rng(actions_seed)
    _, infos = env.reset(seed=seed)
    while True:
        assert [infos[a]["adjacent"] for a in env.possible_agents] == _adjacent_oracle(env.world)
        i = infos["predator_0"]
        assert (i["first_capture_step"] == -1) == (i["captured_steps"] == 0)
        if not env.agents:
            break
        _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})


def test_numpy_integer_actions_take_the_fast_path_and_match_ints():
    env = pursuit_env.parallel_env(**SMALL)
    env.reset(seed=0)
    for t in (np.int64, np.int32, np.uint8, int):
        assert env._joint_fast({a: t(3) for a in env.agents}) is not None
    assert env._joint_fast({a: True for a in env.agents}) is None      # bools are checked
    assert env._joint_fast({a: np.int64(5) for a in env.agents}) is None  # out of range
    assert env._joint_fast({a: np.array(2) for a in env.agents}) is None  # 0-d arrays: checked

    a, b = pursuit_env.parallel_env(**SMALL), pursuit_env.parallel_env(**SMALL)
    a.reset(seed=9)
    b.reset(seed=9)
    rng = np.random.default_rng(0)
    while a.agents:
        acts = rng.integers(0, 5, len(a.agents))
        ra = a.step({ag: int(x) for ag, x in zip(a.agents, acts)})
        rb = b.step({ag: x for ag, x in zip(b.agents, acts)})  # np.int64
        assert ra[1] == rb[1] and ra[4] == rb[4]


def test_human_mode_env_pickles_and_deep_copies_without_its_figure(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env = pursuit_env.parallel_env(render_mode="human", **SMALL)
    env.reset(seed=2)
    env.step({a: 1 for a in env.agents})
    assert env._window is not None
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert clone._window is None
        assert env._window is not None  # the original keeps its window
        acts = {a: 2 for a in env.agents}
        c_out, o_out = clone.step(acts), copy.deepcopy(env).step(acts)
        assert c_out[1] == o_out[1] and c_out[4] == o_out[4]
        assert clone._window is not None  # reopened by the step's render
        clone.close()
    env.close()


def test_pickled_env_replays_the_same_episode():
    env = pursuit_env.parallel_env(**SMALL)
    clone = pickle.loads(pickle.dumps(env))
    assert _episode(env, 4) == _episode(clone, 4)
