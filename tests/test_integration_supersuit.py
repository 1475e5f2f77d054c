"""SuperSuit's wrappers on the ParallelEnv: frame skip with a random range
(drawn from ``env.np_random``), sticky actions, and the Gymnasium-style
vector env. Skipped without supersuit."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("supersuit")

import supersuit as ss  # noqa: E402

import pursuit_env  # noqa: E402
from pursuit_env.parallel import INFO_KEYS  # noqa: E402

GAME = dict(grid_size=7, n_predators=4, max_cycles=9)


def _play(env, seed: int) -> list[float]:
    env.reset(seed=seed)
    totals = []
    while env.agents:
        _, rew, _, trunc, infos = env.step({a: 3 for a in env.agents})
        totals.append(sum(rew.values()))
        assert all(tuple(i) == INFO_KEYS for i in infos.values())
    assert all(trunc.values())
    return totals


def test_frame_skip_with_a_random_range_is_seeded_by_reset():
    env = ss.frame_skip_v0(pursuit_env.parallel_env(**GAME), (1, 3))
    a = _play(env, 7)
    assert 3 <= len(a) <= 9
    assert _play(env, 7) == a
    b = ss.frame_skip_v0(pursuit_env.parallel_env(**GAME), 3)
    assert len(_play(b, 0)) == 3


def test_sticky_actions_run():
    env = ss.sticky_actions_v0(pursuit_env.parallel_env(**GAME), repeat_action_probability=0.5)
    assert len(_play(env, 1)) == GAME["max_cycles"]


def test_gymnasium_style_vector_env_across_episodes():
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(pursuit_env.parallel_env(**GAME)),
                                2, num_cpus=0, base_class="gymnasium")
    obs, infos = vec.reset(seed=0)
    assert obs.shape == (8, 32)
    ends = 0
    for _ in range(2 * GAME["max_cycles"]):
        obs, rew, term, trunc, infos = vec.step(np.full(8, 2))
        ends += int(np.sum(trunc))
        assert not np.any(term)
    assert ends == 2 * 8  # two episodes of every slot, each ended by truncation
    vec.close()
