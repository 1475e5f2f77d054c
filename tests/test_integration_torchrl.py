"""TorchRL: ``PettingZooWrapper`` over the ParallelEnv, ``check_env_specs``, a
rollout and a collector across episodes, with every info key in the specs.
Skipped without torchrl."""

from __future__ import annotations

import warnings

import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import pursuit_env  # noqa: E402
from pursuit_env.parallel import INFO_KEYS  # noqa: E402

try:  # torchrl >= 0.11 names the single-process collector Collector
    from torchrl.collectors import Collector  # noqa: E402
except ImportError:  # pragma: no cover - older torchrl
    from torchrl.collectors import SyncDataCollector as Collector  # noqa: E402

GAME = dict(grid_size=7, n_predators=5, max_cycles=6, observation="sensors16")


def _make() -> PettingZooWrapper:
    """The README's TorchRL snippet."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "tested with pettingzoo 1.24.3"
        return PettingZooWrapper(env=pursuit_env.parallel_env(**GAME), use_mask=False,
                                 categorical_actions=True, seed=0)


def test_specs_hold_every_info_key():
    env = _make()
    check_env_specs(env)
    assert list(env.group_map) == ["predator"]
    info_spec = env.full_observation_spec["predator", "info"]
    assert set(info_spec.keys()) == set(INFO_KEYS)


def test_rollout_reports_the_episode_metrics():
    env = _make()
    td = env.rollout(GAME["max_cycles"] + 5)
    assert td.batch_size == torch.Size([GAME["max_cycles"]])  # stops at the truncation
    info = td["next", "predator", "info"]
    assert info["team_reward"].shape == (GAME["max_cycles"], GAME["n_predators"])
    rewards = td["next", "predator", "reward"].sum(dim=(1, 2)).cumsum(0)
    # every predator sees the team's running total
    torch.testing.assert_close(info["team_reward"][:, 0], rewards.to(torch.float32))
    fc, cs = info["first_capture_step"], info["captured_steps"]
    assert bool(((fc == -1) == (cs == 0)).all())
    assert env._env.unwrapped.episode_metrics()["team_reward"] == pytest.approx(
        float(info["team_reward"][-1, 0]))


def test_collector_runs_across_episodes():
    env = _make()
    frames = 2 * GAME["max_cycles"]
    collector = Collector(env, policy=None, frames_per_batch=frames, total_frames=2 * frames)
    batches = 0
    for batch in collector:
        batches += 1
        assert batch["next", "predator", "observation"].shape == (frames, GAME["n_predators"], 16)
        assert set(batch["next", "predator", "info"].keys()) == set(INFO_KEYS)
        assert int(batch["next", "done"].sum()) == 2  # two whole episodes per batch
    collector.shutdown()
    assert batches == 2
