"""SB3 baselines: the native VecEnv against the SuperSuit route, SB3's checks, tiny training runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.utils import check_for_correct_spaces  # noqa: E402
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecMonitor  # noqa: E402

from baselines import sb3_agents  # noqa: E402
from baselines.vec_env import PursuitVecEnv, make_supersuit_vec_env, make_vec_env  # noqa: E402
from pursuit.cli import main as pursuit  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.core import BatchedPursuit  # noqa: E402
from pursuit_env.evaluate import run_episodes  # noqa: E402

pytestmark = pytest.mark.rl

SMALL = PursuitConfig(grid_size=7, n_predators=5)


# -- native VecEnv vs SuperSuit --------------------------------------------------------
@pytest.mark.parametrize("config", [PursuitConfig(), SMALL, PursuitConfig(end_on_capture=True,
                                                                            n_predators=30)],
                         ids=["default", "small", "end_on_capture"])
@pytest.mark.parametrize("n_worlds", [1, 3])
def test_native_matches_supersuit(config, n_worlds):
    native = PursuitVecEnv(n_worlds, config, seed=7, seed_scheme="concat")
    ss = make_supersuit_vec_env(n_worlds, config, seed=7)
    assert native.num_envs == ss.num_envs == n_worlds * config.n_predators
    np.testing.assert_array_equal(native.reset(), ss.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(3 * config.max_cycles + 5):  # several episodes, through auto-resets
        a = rng.integers(0, 5, native.num_envs)
        o1, r1, d1, i1 = native.step(a)
        o2, r2, d2, i2 = ss.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2.astype(bool))
        for k in np.flatnonzero(d1):
            ends += 1
            np.testing.assert_array_equal(i1[k]["terminal_observation"], i2[k]["terminal_observation"])
            for key in ("team_reward", "captured_steps", "capture_events", "first_capture_step"):
                assert i1[k][key] == i2[k][key]
    assert ends >= 3 * native.num_envs


def test_native_sequence_seeding_matches_the_core_and_run_episodes():
    env = PursuitVecEnv(4, PursuitConfig(), seed=11)
    core = BatchedPursuit(PursuitConfig())
    state = core.reset(seed=11, n_worlds=4)
    np.testing.assert_array_equal(env.reset(), core.observe(state).reshape(80, -1))
    # VecEnv.seed sets the next reset; without it a reset continues the generators
    env.seed(11)
    np.testing.assert_array_equal(env.reset(), core.observe(state).reshape(80, -1))
    assert not np.array_equal(env.reset(), core.observe(state).reshape(80, -1))


def test_native_slots_are_world_major_and_step_like_the_core():
    cfg = PursuitConfig()
    env = PursuitVecEnv(3, cfg, seed=2, bootstrap_truncated=True)
    env.reset()
    core = BatchedPursuit(cfg)
    state = core.reset(seed=2, n_worlds=3)
    rng = np.random.default_rng(1)
    for t in range(cfg.max_cycles):
        a = rng.integers(0, 5, (3, cfg.n_predators))
        obs, rew, done, infos = env.step(a.reshape(-1))
        state, out = core.step(state, a, inplace=True)
        np.testing.assert_array_equal(rew, out.rewards.reshape(-1))
        if t < cfg.max_cycles - 1:
            np.testing.assert_array_equal(obs, core.observe(state).reshape(60, -1))
            assert not done.any()
    assert done.all()
    final = core.observe(state)
    for b in range(3):
        for i in range(cfg.n_predators):
            info = infos[b * cfg.n_predators + i]
            np.testing.assert_array_equal(info["terminal_observation"], final[b, i])
            assert info["TimeLimit.truncated"] is True
            assert info["team_reward"] == state.team_reward[b]


def test_team_reward_mode_shares_the_world_mean():
    own = PursuitVecEnv(2, seed=3)
    team = PursuitVecEnv(2, seed=3, reward="team")
    own.reset(), team.reset()
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.integers(0, 5, own.num_envs)
        r1, r2 = own.step(a)[1], team.step(a)[1]
        np.testing.assert_allclose(r2.reshape(2, 20), np.repeat(r1.reshape(2, 20).mean(1, keepdims=True),
                                                                  20, axis=1), rtol=1e-6)
    with pytest.raises(ValueError, match="reward"):
        PursuitVecEnv(1, reward="mine")
    with pytest.raises(ValueError, match="native"):
        make_vec_env("supersuit", 1, reward="team")


def test_sb3_checks_on_the_native_vec_env():
    env = PursuitVecEnv(2, SMALL, seed=0)
    assert isinstance(env, VecEnv)
    check_for_correct_spaces(env, env.observation_space, env.action_space)
    env = VecMonitor(VecCheckNan(env, raise_exception=True))
    obs = env.reset()
    assert obs.shape == (10, 32) and obs.dtype == np.float32
    assert env.observation_space.contains(obs[0])
    episodes = 0
    for _ in range(2 * SMALL.max_cycles):
        actions = np.array([env.action_space.sample() for _ in range(env.num_envs)])
        obs, rew, done, infos = env.step(actions)
        assert rew.dtype == np.float32 and done.dtype == bool and len(infos) == env.num_envs
        assert all(env.observation_space.contains(o) for o in obs)
        episodes += sum("episode" in i for i in infos)
    assert episodes == 2 * env.num_envs  # VecMonitor saw every slot's two episodes
    assert env.get_attr("render_mode") == [None] * env.num_envs
    assert env.env_is_wrapped(object) == [False] * env.num_envs
    PPO("MlpPolicy", env, n_steps=8, batch_size=40, device="cpu")  # SB3 accepts it


def test_vec_env_bad_arguments():
    with pytest.raises(ValueError, match="n_worlds"):
        PursuitVecEnv(0)
    with pytest.raises(ValueError, match="seed_scheme"):
        PursuitVecEnv(1, seed_scheme="x")
    with pytest.raises(ValueError, match="vec must be one of"):
        make_vec_env("gpu", 1)
    env = PursuitVecEnv(1)
    env.reset()
    with pytest.raises(ValueError, match="20 actions"):
        env.step(np.zeros(3, np.int64))


# -- training, saving, loading, evaluating ------------------------------------------------
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("sb3")
    ppo = sb3_agents.train("ppo", 1600, seed=1, out=root / "ppo", progress=False,
                           n_worlds=2, n_steps=20, batch_size=200, n_epochs=1, warm_start_episodes=8)
    dqn = sb3_agents.train("dqn", 1200, seed=1, out=root / "dqn", progress=False,
                           n_worlds=1, learning_starts=200, buffer_size=2000, batch_size=32)
    return root, ppo, dqn


def test_train_saves_model_sidecar_and_tensorboard(trained):
    root, ppo, dqn = trained
    for algo, meta in (("ppo", ppo), ("dqn", dqn)):
        d = root / algo
        assert (d / "model.zip").exists()
        side = json.loads((d / "model.json").read_text())
        assert side == meta and side["algo"] == algo
        assert side["agent_steps"] >= side["timesteps"]
        assert side["env_steps"] == side["agent_steps"] // 20
        assert side["wall_seconds"] > 0 and side["config"] == PursuitConfig().to_dict()
        assert list((d / "tb").rglob("events.out.tfevents*"))


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_load_policy_reloads_and_evaluates(trained, algo):
    root = trained[0]
    cfg = PursuitConfig()
    policy = sb3_agents.load_policy(str(root / algo / "model.zip"), cfg, deterministic=True)
    m = run_episodes(policy, cfg, episodes=12, seed=5, batch=12)
    assert m["team_reward"].shape == (12,) and np.all(np.isfinite(m["team_reward"]))
    # deterministic: the same again, and the training directory works as a path
    m2 = run_episodes(sb3_agents.load_policy(str(root / algo), cfg, deterministic=True), cfg,
                      episodes=12, seed=5, batch=5)
    np.testing.assert_array_equal(m["team_reward"], m2["team_reward"])
    # the saved model's actions equal SB3's own predict
    core = BatchedPursuit(cfg)
    state = core.reset(seed=0, n_worlds=3)
    obs = core.observe(state)
    model, meta = sb3_agents.load_model(root / algo / "model.zip")
    assert meta["algo"] == algo and isinstance(model, sb3_agents._CLASSES[algo])
    want, _ = model.predict(obs.reshape(60, -1), deterministic=True)
    np.testing.assert_array_equal(policy(obs, state), want.reshape(3, 20))


def test_sampled_ppo_policy_is_batch_size_free(trained):
    path = str(trained[0] / "ppo" / "model.zip")
    cfg = PursuitConfig()
    a = run_episodes(sb3_agents.load_policy(path, cfg), cfg, 10, seed=3, batch=10)  # samples
    b = run_episodes(sb3_agents.load_policy(path, cfg), cfg, 10, seed=3, batch=3)
    np.testing.assert_array_equal(a["team_reward"], b["team_reward"])


def test_load_policy_detects_algo_without_sidecar_and_checks_obs(trained, tmp_path):
    root = trained[0]
    (tmp_path / "m.zip").write_bytes((root / "dqn" / "model.zip").read_bytes())
    with pytest.raises(ValueError, match="no model.json sidecar"):  # could run pickled code
        sb3_agents.load_model(tmp_path / "m.zip")
    model, meta = sb3_agents.load_model(tmp_path / "m.zip", trust=True)
    assert meta == {"algo": "dqn"} or meta["algo"] == "dqn"
    with pytest.raises(ValueError, match="inputs"):
        sb3_agents.load_policy(str(root / "ppo" / "model.zip"), PursuitConfig(observation="sensors16"))
    with pytest.raises(FileNotFoundError):
        sb3_agents.load_policy(str(tmp_path / "none.zip"), PursuitConfig())


def test_train_supersuit_route_and_bad_options(tmp_path):
    meta = sb3_agents.train("ppo", 400, seed=0, out=tmp_path / "ss", vec="supersuit", progress=False,
                            tensorboard=False, n_worlds=1, n_steps=20, batch_size=100, n_epochs=1,
                            warm_start="none")
    assert meta["vec"] == "supersuit" and (tmp_path / "ss" / "model.zip").exists()
    with pytest.raises(ValueError, match="unknown ppo option"):
        sb3_agents.train("ppo", 10, out=tmp_path / "x", progress=False, buffer_size=3)
    with pytest.raises(ValueError, match="algorithm"):
        sb3_agents.train("a2c", 10, out=tmp_path / "x", progress=False)


def test_cli_train(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["baseline", "train", "ppo", "--timesteps", "400", "--seed", "2", "--out", str(out),
            "--n-worlds", "1", "--set", "n_steps=20", "--set", "batch_size=100", "--no-progress",
            "--warm-start", "none"]
    assert pursuit(args) == 0
    assert "saved" in capsys.readouterr().out
    assert json.loads((out / "model.json").read_text())["seed"] == 2
    assert pursuit(args) == 2  # refuses to overwrite
    assert "--force" in capsys.readouterr().err
    assert pursuit(args + ["--force"]) == 0
    assert pursuit(["baseline", "train", "ppo", "--timesteps", "10", "--out", str(tmp_path / "y"),
                    "--set", "nonsense=1"]) == 2


# -- held-out evaluations during training (the learning curve) ----------------------------
def test_held_out_evaluations_during_training_leave_the_training_unchanged(tmp_path):
    kw = dict(seed=3, progress=False, tensorboard=False, n_worlds=2, n_steps=20, batch_size=200,
              n_epochs=1, warm_start="none")
    # one rollout = 2 worlds x 20 steps x 20 predators = 800 agent-steps; 3 rollouts
    meta = sb3_agents.train("ppo", 2400, out=tmp_path / "ev", eval_every=800, eval_episodes=10, **kw)
    plain = sb3_agents.train("ppo", 2400, out=tmp_path / "plain", **kw)
    assert not (tmp_path / "plain" / "metrics.csv").exists()
    assert meta["cpu_seconds"] > 0 and plain["cpu_seconds"] > 0
    assert meta["eval"] == {"every": 800, "episodes": 10, "seed": sb3_agents.EVAL_SEED}
    import csv

    with open(tmp_path / "ev" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == sb3_agents.METRICS_COLUMNS
    # evaluated when rollouts 2 and 3 start (after 800 and 1600 steps) and at the end
    assert [int(r["agent_steps"]) for r in rows] == [800, 1600, 2400]
    assert [int(r["env_steps"]) for r in rows] == [40, 80, 120]
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    cpu = [float(r["cpu_seconds"]) for r in rows]
    assert cpu == sorted(cpu) and cpu[-1] <= meta["cpu_seconds"]
    # the last row is the saved model played on the same held-out episodes
    cfg = PursuitConfig()
    m = run_episodes(sb3_agents.load_policy(str(tmp_path / "ev"), cfg), cfg, 10,
                     seed=sb3_agents.EVAL_SEED)
    assert float(rows[-1]["eval_team_reward"]) == pytest.approx(m["team_reward"].mean(), abs=1e-4)
    assert float(rows[-1]["eval_capture_rate"]) == pytest.approx(
        (m["captured_steps"] > 0).mean(), abs=1e-4)
    # evaluating consumed no random state of the training: the same weights
    a, _ = sb3_agents.load_model(tmp_path / "ev")
    b, _ = sb3_agents.load_model(tmp_path / "plain")
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items(),
                                  strict=True):
        assert ka == kb
        np.testing.assert_array_equal(va.numpy(), vb.numpy())
    with pytest.raises(ValueError, match="eval_every"):
        sb3_agents.train("ppo", 10, out=tmp_path / "x", eval_every=-1, **kw)


def test_cli_eval_every_is_for_sb3_only(tmp_path, capsys):
    out = tmp_path / "cli"
    assert pursuit(["baseline", "train", "dqn", "--timesteps", "400", "--out", str(out),
                    "--n-worlds", "1", "--set", "learning_starts=100", "--eval-every", "200",
                    "--eval-episodes", "4", "--no-progress"]) == 0
    text = (out / "metrics.csv").read_text().splitlines()
    assert text[0] == ",".join(sb3_agents.METRICS_COLUMNS) and len(text) == 1 + 2
    assert pursuit(["baseline", "train", "dqn", "--timesteps", "10", "--out", str(tmp_path / "y"),
                    "--eval-episodes", "4"]) == 2
    assert "--eval-every" in capsys.readouterr().err
    assert pursuit(["baseline", "train", "mappo", "--out", str(tmp_path / "z"),
                    "--eval-every", "100"]) == 2
    assert "--set eval_every" in capsys.readouterr().err
