"""PPO's training recipe: curricula, linear schedules, the sensors16 input, the greedy warm start."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

from baselines import sb3_agents  # noqa: E402
from baselines.curriculum import CURRICULA, Stage, parse_curriculum, stage_steps  # noqa: E402
from baselines.policies import SensorBits, policy_kwargs  # noqa: E402
from baselines.schedules import LinearSchedules, linear  # noqa: E402
from baselines.vec_env import PursuitVecEnv  # noqa: E402
from baselines.warmstart import demonstrations, warm_start  # noqa: E402
from pursuit.cli import main as pursuit  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.core import BatchedPursuit  # noqa: E402

pytestmark = pytest.mark.rl

TINY = {"n_worlds": 1, "n_steps": 20, "batch_size": 100, "n_epochs": 1, "warm_start": "none"}


# -- curriculum --------------------------------------------------------------------------
def test_parse_curriculum_names_json_files_and_stages(tmp_path):
    assert parse_curriculum(None) == CURRICULA["none"] == (Stage(1.0),)
    rt = parse_curriculum("random-ties")
    assert [s.game for s in rt] == [{"prey_policy": "random_ties"}, {}]
    text = '[{"fraction": 1, "game": {"prey_policy": "random_ties"}, "reward": "team"}, {"fraction": 3}]'
    st = parse_curriculum(text)
    assert st == (Stage(1, {"prey_policy": "random_ties"}, "team"), Stage(3))
    f = tmp_path / "c.json"
    f.write_text(text)
    assert parse_curriculum(str(f)) == st
    assert parse_curriculum([s.to_dict() for s in st]) == st  # round trip
    assert st[0].config(PursuitConfig()) == PursuitConfig(prey_policy="random_ties")
    assert st[1].config(PursuitConfig(grid_size=7)) == PursuitConfig(grid_size=7)


@pytest.mark.parametrize("spec, match", [
    ("easy", "curriculum must be one of"),
    ("[]", "non-empty list"),
    ('[{"game": {}}]', "with 'fraction'"),
    ('[{"fraction": 0}]', "fraction must be a number > 0"),
    ('[{"fraction": 1, "steps": 3}]', "unknown stage key"),
    ('[{"fraction": 1, "game": {"prey_tie": "random"}}]', "unknown option"),
    ('[{"fraction": 1, "game": {"prey_ties": "sometimes"}}]', "prey_ties must be one of"),
    ('[{"fraction": 1, "reward": "mine"}]', r"stages\[0\]\.reward must be one of"),
])
def test_parse_curriculum_bad_input(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_curriculum(spec)


def test_stage_steps_split_the_budget():
    assert stage_steps(1000, (Stage(0.4), Stage(0.6))) == [400, 600]
    assert stage_steps(10, (Stage(1), Stage(1), Stage(1))) == [3, 4, 3]
    assert stage_steps(2, (Stage(0.001), Stage(1))) == [1, 1]  # no stage left empty
    for n in (1, 7, 999, 10_000_001):
        assert sum(stage_steps(n, parse_curriculum("random-ties"))) == n


# -- schedules ---------------------------------------------------------------------------
def test_linear_schedule_values():
    assert linear(0.1, None, 50, 100) == 0.1
    assert linear(0.1, 0.0, 0, 100) == 0.1
    assert linear(0.1, 0.0, 50, 100) == pytest.approx(0.05)
    assert linear(0.1, 0.0, 500, 100) == 0.0  # clipped at the end


def test_linear_schedules_callback_follows_the_global_step_count():
    class Fake:
        num_timesteps = 0
        ent_coef = 0.5
        lr_schedule = None

    cb = LinearSchedules(1000, (0.2, 0.0), (1e-3, None))
    cb.model = Fake()
    for done, ent in ((0, 0.2), (250, 0.15), (1000, 0.0), (4000, 0.0)):
        cb.model.num_timesteps = done
        cb._on_rollout_end()
        assert cb.model.ent_coef == pytest.approx(ent)
        assert cb.model.lr_schedule(0.3) == 1e-3  # constant rate, whatever SB3's progress


def test_training_applies_the_schedules_and_the_curriculum(tmp_path):
    stages = [{"fraction": 1, "game": {"prey_policy": "random_ties"}, "reward": "team"}, {"fraction": 1}]
    meta = sb3_agents.train("ppo", 1600, seed=3, out=tmp_path / "m", progress=False, tensorboard=False,
                            curriculum=stages, ent_coef=0.1, ent_coef_end=0.0, learning_rate=1e-3,
                            learning_rate_end=1e-4, **TINY)
    assert meta["curriculum"] == [{"fraction": 1, "game": {"prey_policy": "random_ties"}, "reward": "team"},
                                  {"fraction": 1, "game": {}}]
    assert meta["agent_steps"] >= 1600 and meta["config"] == PursuitConfig().to_dict()
    model = PPO.load(tmp_path / "m" / "model.zip", device="cpu")
    # the last update follows the rollout that reaches 1600 of 1600 steps: the end values
    assert model.ent_coef == pytest.approx(0.0)
    assert model.lr_schedule(1.0) == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="warm_start must be one of"):
        sb3_agents.train("ppo", 100, out=tmp_path / "x", progress=False, **{**TINY, "warm_start": "smart"})
    with pytest.raises(ValueError, match="curriculum stages must keep"):
        sb3_agents.train("ppo", 100, out=tmp_path / "x", progress=False, tensorboard=False,
                         curriculum=[{"fraction": 1, "game": {"observation": "sensors16"}}], **TINY)


# -- the sensors16 input -----------------------------------------------------------------
def test_sensors16_policy_ignores_the_duplicate_bits():
    env = PursuitVecEnv(1, seed=0)
    model = PPO("MlpPolicy", env, n_steps=20, batch_size=100, device="cpu", seed=0,
                policy_kwargs=policy_kwargs([16], "sensors16", 16))
    assert isinstance(model.policy.features_extractor, SensorBits)
    assert model.observation_space.shape == (32,)  # still the paper's 32 inputs
    rng = np.random.default_rng(0)
    x = torch.as_tensor(rng.integers(0, 2, (50, 32)).astype(np.float32))
    y = x.clone()
    y[:, 16:] = torch.as_tensor(rng.integers(0, 2, (50, 16)).astype(np.float32))
    with torch.no_grad():
        px = model.policy.get_distribution(x).distribution.probs
        py = model.policy.get_distribution(y).distribution.probs
        pz = model.policy.get_distribution(1 - x).distribution.probs
    torch.testing.assert_close(px, py)
    assert not torch.allclose(px, pz)
    with pytest.raises(ValueError, match="policy_inputs must be one of"):
        policy_kwargs([16], "sensors8", 16)


def test_train_with_sensors16_plays_the_paper_game(tmp_path):
    sb3_agents.train("ppo", 400, out=tmp_path / "s", progress=False, tensorboard=False,
                     policy_inputs="sensors16", **TINY)
    policy = sb3_agents.load_policy(str(tmp_path / "s"), PursuitConfig())
    core = BatchedPursuit(PursuitConfig())
    state = core.reset(seed=1, n_worlds=2)
    assert policy(core.observe(state), state).shape == (2, 20)


# -- warm start --------------------------------------------------------------------------
def test_demonstrations_record_greedy_play_and_returns():
    cfg = PursuitConfig()
    obs, act, ret = demonstrations("greedy", cfg, episodes=3, seed=4, gamma=0.0)
    assert obs.shape == (3 * 20 * 20, 32) and act.shape == ret.shape == (1200,)
    # greedy EATs whenever the prey is adjacent (prey bits k=1: 8, 10, 12, 14)
    adjacent = obs[:, [8, 10, 12, 14]].any(axis=1)
    assert adjacent.any() and np.all(act[adjacent] == 0)
    # gamma 0: the return is the step's own reward, f1 + f2 in {0, 1, 2}
    assert set(np.unique(ret)) <= {0.0, 1.0, 2.0}
    # the episodes' reward sums equal run_episodes' team rewards for the same seeds
    from baselines.scripted import make_team
    from pursuit_env.evaluate import run_episodes

    m = run_episodes(make_team("greedy", cfg, 4), cfg, episodes=3, seed=4)
    np.testing.assert_allclose(ret.reshape(20, 3, 20).sum(axis=(0, 2)), m["team_reward"])
    # team mode: every predator of a world gets the same return
    _, _, team = demonstrations("greedy", cfg, episodes=2, seed=4, gamma=0.9, reward="team")
    assert np.allclose(team.reshape(20, 2, 20), team.reshape(20, 2, 20)[:, :, :1])
    with pytest.raises(ValueError, match="team must be one of"):
        demonstrations("smart", cfg, 1)
    with pytest.raises(ValueError, match="reward must be one of"):
        demonstrations("greedy", cfg, 1, reward="mine")


def test_warm_start_imitates_greedy_beside_the_prey():
    cfg = PursuitConfig()
    model = PPO("MlpPolicy", PursuitVecEnv(1, seed=0), n_steps=20, batch_size=100, device="cpu", seed=0)
    stats = warm_start(model, "greedy", cfg, episodes=60, epochs=6, batch_size=512, lr=3e-3)
    assert set(stats) == {"bc_loss", "value_loss", "agreement"}
    x = np.zeros((4, 32), np.float32)
    for row, bit in enumerate((8, 10, 12, 14)):  # prey adjacent left, right, up, down
        x[row, [bit, bit + 16]] = 1
    with torch.no_grad():
        probs = model.policy.get_distribution(torch.as_tensor(x)).distribution.probs.numpy()
    assert np.all(probs[:, 0] > 0.8)  # EAT, as greedy does


def test_cli_flags_and_default_timesteps(tmp_path, monkeypatch):
    monkeypatch.setitem(sb3_agents.DEFAULT_TIMESTEPS, "ppo", 400)
    out = tmp_path / "cli"
    args = ["baseline", "train", "ppo", "--out", str(out), "--n-worlds", "1", "--set", "n_steps=20",
            "--set", "batch_size=100", "--no-progress", "--curriculum", "random-ties",
            "--warm-start", "greedy", "--set", "warm_start_episodes=4", "--reward", "team"]
    assert pursuit(args) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["timesteps"] == 400 and meta["reward"] == "team"
    assert [s["game"] for s in meta["curriculum"]] == [{"prey_policy": "random_ties"}, {}]
    assert meta["hyperparameters"]["warm_start"] == "greedy" and "agreement" in meta["warm_start"]
    assert pursuit(["baseline", "train", "ppo", "--out", str(tmp_path / "y"),
                    "--curriculum", "hard"]) == 2
