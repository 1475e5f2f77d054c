"""RLlib: the PettingZoo wrappers, and the shared-policy PPO route
(``examples/rllib_ppo.py``: two remote env runners on a local Ray) scored by
``pursuit eval`` and ``pursuit compare``. Skipped without ray[rllib]."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv, PettingZooEnv  # noqa: E402

import pursuit_env  # noqa: E402
from baselines import rllib_agents  # noqa: E402
from pursuit.cli import main as pursuit  # noqa: E402
from pursuit_env import PursuitConfig  # noqa: E402
from pursuit_env.evaluate import run_episodes  # noqa: E402
from pursuit_env.parallel import INFO_KEYS  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
GAME = dict(grid_size=7, n_predators=4, max_cycles=5, observation="sensors16")


def test_parallel_pettingzoo_env_wrapper():
    env = ParallelPettingZooEnv(pursuit_env.parallel_env(**GAME))
    obs, infos = env.reset(seed=0)
    assert set(obs) == {f"predator_{i}" for i in range(4)}
    assert all(tuple(i) == INFO_KEYS for i in infos.values())
    for _ in range(GAME["max_cycles"]):
        obs, rew, term, trunc, infos = env.step({a: np.int64(1) for a in obs})
    assert trunc["__all__"] and not term["__all__"]
    assert all(tuple(i) == INFO_KEYS for i in infos.values())


def test_aec_pettingzoo_env_wrapper():
    env = PettingZooEnv(pursuit_env.env(**GAME))
    obs, infos = env.reset(seed=0)
    steps = 0
    while True:
        agent = next(iter(obs))
        obs, rew, term, trunc, infos = env.step({agent: 2})
        steps += 1
        if term["__all__"] or trunc["__all__"] or steps > 100:
            break
    assert trunc["__all__"] and steps == GAME["n_predators"] * GAME["max_cycles"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """One tiny training run of the example script, in a fresh process."""
    tmp = tmp_path_factory.mktemp("rllib")
    cfg = tmp / "game.json"
    cfg.write_text(json.dumps(GAME))
    out = tmp / "ppo"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    res = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "rllib_ppo.py"), "--timesteps", "800",
         "--env-runners", "2", "--seed", "3", "--out", str(out), "--config", str(cfg),
         "--set", "train_batch_size=100", "--set", "minibatch_size=100"],
        capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "saved" in res.stdout and "2 env runners" in res.stdout
    return out


def test_training_saves_a_checkpoint_and_its_sidecar(trained):
    assert rllib_agents.is_rllib_model(trained)
    meta = rllib_agents.read_sidecar(trained)
    assert meta["engine"] == "rllib" and meta["env_runners"] == 2 and meta["seed"] == 3
    assert meta["agent_steps"] >= 800 and meta["agent_steps"] == meta["env_steps"] * 4
    assert PursuitConfig.from_dict(meta["config"]) == PursuitConfig(**GAME)
    assert (trained / "checkpoint" / "learner_group" / "learner" / "rl_module" / "shared").is_dir()


def test_loaded_policy_plays_and_does_not_depend_on_the_batch(trained):
    import ray

    cfg = PursuitConfig(**GAME)
    policy = rllib_agents.load_policy(trained)
    assert not ray.is_initialized()  # loading the policy starts no Ray
    a = run_episodes(policy, cfg, 12, seed=5, batch=12)
    b = run_episodes(policy, cfg, 12, seed=5, batch=5)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    det = rllib_agents.load_policy(trained, deterministic=True)
    acts = det(np.zeros((2, 4, cfg.obs_dim), np.float32), None)
    assert acts.shape == (2, 4) and acts.dtype == np.int64 and ((0 <= acts) & (acts <= 4)).all()


def test_a_game_with_another_observation_size_is_refused(trained):
    with pytest.raises(ValueError, match="takes 16 inputs but the game gives 32"):
        rllib_agents.load_policy(trained, PursuitConfig(grid_size=7, n_predators=4))


def test_pursuit_eval_and_compare_score_it_like_any_team(trained, tmp_path, capsys):
    # RLlib checkpoints load through pickle: never without --trust-model.
    assert pursuit(["eval", str(trained), "--episodes", "10", "--seed", "11", "--json"]) == 2
    assert "--trust-model" in capsys.readouterr().err
    assert pursuit(["eval", str(trained), "--episodes", "10", "--seed", "11", "--json",
                    "--trust-model"]) == 0
    s = json.loads(capsys.readouterr().out)
    # pursuit eval seeds the team's own draws with its evaluation seed, as for every team.
    direct = run_episodes(rllib_agents.load_policy(trained, seed=11), PursuitConfig(**GAME), 10,
                          seed=11)
    assert s["episodes"] == 10
    assert s["team_reward"]["mean"] == pytest.approx(float(np.mean(direct["team_reward"])))

    cfg = tmp_path / "game.json"
    cfg.write_text(json.dumps(GAME))
    out = tmp_path / "cmp"
    assert pursuit(["compare", "--teams", f"random,RL={trained}", "--episodes", "10",
                    "--config", str(cfg), "--out", str(out), "--trust-model"]) == 0
    table = (out / "compare.md").read_text()
    assert "| RL |" in table and "| random |" in table
    row = next(r for r in (out / "compare.csv").read_text().splitlines() if r.startswith("RL,"))
    assert f",{rllib_agents.read_sidecar(trained)['agent_steps']}," in row  # its training cost
