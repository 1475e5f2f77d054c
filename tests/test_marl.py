"""The MARL route: the native batched TorchRL env, the BenchMARL trainers and their model files.

- ``PursuitTorchEnv`` passes TorchRL's ``check_env_specs`` and plays the ParallelEnv's
  game step for step (observations, rewards, ends, the global state, auto-reset);
  team reward, capture bonus and the prey-centred state on hand-worked layouts.
- ``pursuit baseline train <algo>`` end to end for every algorithm of the registry
  (tiny budgets), then ``pursuit eval`` of the saved folder prints the trainer's own
  numbers; a run stopped by SIGINT resumes to the same model, byte for byte (MAPPO
  and QMIX, whose replay memory is saved only as far as it is filled).
- Saved models: the numpy team equals the torch policy; a missing or altered sidecar,
  altered weights or a pickled array are refused with one line and exit code 2, and
  nothing in the files runs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from cli_helpers import interrupt_at  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from baselines import marl, marl_policy  # noqa: E402
from baselines.torchrl_env import PursuitTorchEnv, global_state  # noqa: E402
from pursuit.cli import main  # noqa: E402
from pursuit_common.signals import RunInterrupted  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.core import BatchedPursuit  # noqa: E402
from pursuit_env.evaluate import run_episodes  # noqa: E402
from pursuit_env.parallel import PursuitParallelEnv  # noqa: E402

pytestmark = pytest.mark.marl

TINY = ["--n-worlds", "4", "--no-progress", "--set", "minibatch_frames=40", "--set", "eval_every=1",
        "--set", "eval_episodes=8", "--set", "final_episodes=16", "--set", "hidden=[16]",
        "--set", "critic_hidden=[16]", "--set", "updates_per_iteration=2", "--set", "batch_frames=16",
        "--set", "checkpoint_seconds=0"]


@pytest.mark.parametrize("options", [{}, {"observation": "sensors16", "n_predators": 6, "grid_size": 7},
                                     {"end_on_capture": True}])
def test_env_specs(options):
    check_env_specs(PursuitTorchEnv(3, PursuitConfig(**options), seed=1))


def _actions(rng, b, n):
    return torch.from_numpy(rng.integers(0, 5, size=(b, n)))


def test_env_matches_parallel_env_step_for_step():
    """World 0 of the batched env is ``PursuitParallelEnv.reset(seed)``, episode after
    episode (auto-reset continues its generator); world b follows the core from (seed, b)."""
    cfg = PursuitConfig()
    env = PursuitTorchEnv(3, cfg, seed=5, reward="own", state="grid")
    par = PursuitParallelEnv(config=cfg)
    core = BatchedPursuit(cfg)
    td = env.reset()
    obs, _ = par.reset(seed=5)
    others = core.reset(seed=5, n_worlds=1, world_offset=2)
    rng = np.random.default_rng(0)
    for _ in range(2 * cfg.max_cycles + 3):
        np.testing.assert_array_equal(td["agents", "observation"][0].numpy(),
                                      np.stack([obs[a] for a in par.possible_agents]))
        np.testing.assert_array_equal(td["agents", "observation"][2].numpy(), core.observe(others)[0])
        s = par.state()
        np.testing.assert_array_equal(td["state"][0, :100].numpy(), s[..., 0].ravel())
        np.testing.assert_array_equal(td["state"][0, 100:200].numpy(), s[..., 1].ravel())
        a = _actions(rng, 3, cfg.n_predators)
        td["agents", "action"] = a
        out, td = env.step_and_maybe_reset(td)
        obs, rew, term, trunc, _ = par.step({f"predator_{i}": int(a[0, i]) for i in range(20)})
        others, res = core.step(others, a[2:3].numpy())
        np.testing.assert_array_equal(out["next", "agents", "reward"][0, :, 0].numpy(),
                                      np.array([rew[f"predator_{i}"] for i in range(20)], np.float32))
        np.testing.assert_array_equal(out["next", "agents", "reward"][2, :, 0].numpy(), res.rewards[0])
        done = bool(out["next", "done"][0])
        assert done == (trunc["predator_0"] or term["predator_0"])
        if done:
            obs, _ = par.reset()
            core.reset_done(others, np.ones(1, np.bool_))


def _ring_world(core):
    """Prey at (5, 5), the four predators on its neighbours: encircled."""
    return core.reset(seed=0, n_worlds=1, predators=[[5, 4], [5, 6], [4, 5], [6, 5]], prey=[[5, 5]])


@pytest.mark.parametrize("reward, bonus, want", [("own", 0.0, 2.0), ("team", 0.0, 2.0),
                                                 ("team", 20.0, 7.0), ("own", 8.0, 4.0)])
def test_rewards_on_an_encircled_prey(reward, bonus, want):
    """Four predators around the prey all EAT: each gets f1 + f2 = 2; the team mean is 2;
    a bonus of b per encircled step adds b / N = b / 4 to each."""
    cfg = PursuitConfig(n_predators=4)
    env = PursuitTorchEnv(1, cfg, reward=reward, capture_bonus=bonus)
    env.hold(_ring_world(env.core))
    td = env.reset()
    td["agents", "action"] = torch.zeros(1, 4, dtype=torch.int64)
    out = env.step(td)
    np.testing.assert_allclose(out["next", "agents", "reward"][0, :, 0].numpy(), [want] * 4)


def test_team_reward_is_the_worlds_mean():
    cfg = PursuitConfig(n_predators=4)
    env = PursuitTorchEnv(1, cfg, reward="team")
    # Only predator 0 is beside the prey: own rewards (1, 0, 0, 0), team mean 0.25 each.
    env.hold(env.core.reset(seed=0, n_worlds=1, predators=[[5, 4], [0, 0], [0, 2], [2, 0]],
                            prey=[[5, 5]]))
    td = env.reset()
    td["agents", "action"] = torch.zeros(1, 4, dtype=torch.int64)
    r = env.step(td)["next", "agents", "reward"][0, :, 0].numpy()
    own = BatchedPursuit(cfg)
    w = own.reset(seed=0, n_worlds=1, predators=[[5, 4], [0, 0], [0, 2], [2, 0]], prey=[[5, 5]])
    _, res = own.step(w, np.zeros((1, 4), np.int64))
    np.testing.assert_allclose(r, [res.rewards[0].mean()] * 4)


def test_prey_centred_state():
    """Prey at (0, 0) lands on the centre (5, 5); a predator at (0, 1) on (5, 6), one at (9, 9)
    on (4, 4); the last entry is the elapsed fraction of the episode."""
    cfg = PursuitConfig(n_predators=2)
    core = BatchedPursuit(cfg)
    w = core.reset(seed=0, n_worlds=1, predators=[[0, 1], [9, 9]], prey=[[0, 0]])
    s = global_state(w, cfg)[0]
    pred, prey = s[:100].reshape(10, 10), s[100:200].reshape(10, 10)
    assert prey[5, 5] == 1 and prey.sum() == 1
    assert pred[5, 6] == 1 and pred[4, 4] == 1 and pred.sum() == 2
    assert s[-1] == 0.0


def test_env_rejects_bad_arguments():
    with pytest.raises(ValueError, match="reward"):
        PursuitTorchEnv(2, reward="mine")
    with pytest.raises(ValueError, match="n_worlds"):
        PursuitTorchEnv(0)
    with pytest.raises(TypeError, match="config"):
        PursuitTorchEnv(2, config="x")
    with pytest.raises(ValueError, match="capture_bonus"):
        PursuitTorchEnv(2, capture_bonus=float("nan"))


@pytest.mark.slow
@pytest.mark.parametrize("algo", marl.marl_algorithms.ALGOS)
def test_train_then_eval_end_to_end(algo, tmp_path, capsys):
    out = tmp_path / algo
    assert main(["baseline", "train", algo, "--timesteps", "4800", "--out", str(out), *TINY]) == 0
    for name in ("model.npz", "model.json", "metrics.csv", "reward.png", "summary.json", "config.json"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "model.json").read_text())
    assert meta["algo"] == algo and meta["training"]["agent_steps"] == 4800
    # PPO and SAC sample their policy's softmax; the Q-learners take the best Q-value.
    assert meta["act"] == ("sample" if algo in ("mappo", "ippo", "masac", "isac") else "argmax")
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and "eval_team_reward" in rows[0]
    line = capsys.readouterr().out.strip().splitlines()[-1]
    summary = json.loads((out / "summary.json").read_text())
    tr = summary["team_reward"]
    assert f"team reward {tr['mean']:.2f} [{tr['ci_low']:.2f}, {tr['ci_high']:.2f}]" in line
    assert f"capture rate {summary['capture_rate']['mean']:.1%}" in line
    assert not (out / "checkpoint.pt").exists()  # a finished run leaves nothing to resume
    # pursuit eval on the folder: the same protocol, the same numbers as the final line.
    assert main(["eval", str(out), "--episodes", "16", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["team_reward"]["mean"] == pytest.approx(tr["mean"], abs=1e-9)
    assert res["captured"]["mean"] == pytest.approx(summary["capture_rate"]["mean"], abs=1e-9)


_interrupt_at = interrupt_at


RESUME_CFG = dict(agent_steps=4 * 20 * 20 * 3, n_worlds=4, minibatch_frames=40, eval_every=1,
                  eval_episodes=8, final_episodes=16, hidden=(16,), critic_hidden=(16,),
                  checkpoint_seconds=1e6, updates_per_iteration=2, batch_frames=16)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["mappo", "qmix"])
def test_resume_after_sigint_is_identical(algo, tmp_path, monkeypatch):
    cfg = dict(RESUME_CFG, algo=algo)
    marl.train(marl.MarlConfig(**cfg), tmp_path / "whole", progress=False)
    restore = _interrupt_at(monkeypatch, 2)
    with pytest.raises(RunInterrupted):
        marl.train(marl.MarlConfig(**cfg), tmp_path / "cut", progress=False)
    assert not (tmp_path / "cut" / "model.npz").exists()
    # Only the filled part of the replay memory is saved (QMIX's default memory is
    # 200,000 frames, about 1.5 GB preallocated).
    assert (tmp_path / "cut" / "checkpoint.pt").stat().st_size < 20 * 2**20
    restore()
    marl.train(marl.MarlConfig(**cfg), tmp_path / "cut", resume=True, progress=False)
    assert (tmp_path / "cut" / "model.npz").read_bytes() == (tmp_path / "whole" / "model.npz").read_bytes()
    assert _rows(tmp_path / "cut") == _rows(tmp_path / "whole")


def _rows(folder):
    """metrics.csv without its clock columns (the only ones that differ between runs)."""
    import csv

    with open(folder / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_seconds", "cpu_seconds")}
                for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    out = tmp_path_factory.mktemp("marl") / "m"
    cfg = marl.MarlConfig(agent_steps=4 * 20 * 20, n_worlds=4, minibatch_frames=40, eval_every=1,
                          eval_episodes=8, final_episodes=8, hidden=(16, 8), critic_hidden=(16,))
    marl.train(cfg, out, progress=False)
    return out


def test_numpy_team_plays_the_torch_policy(saved):
    team, game = marl_policy.load_policy(saved)
    weights, _ = marl_policy.load_weights(saved)
    net = torch.nn.Sequential(torch.nn.Linear(32, 16), torch.nn.Tanh(), torch.nn.Linear(16, 8),
                              torch.nn.Tanh(), torch.nn.Linear(8, 5))
    with torch.no_grad():
        for layer, (w, b) in zip([net[0], net[2], net[4]], zip(weights[0::2], weights[1::2])):
            layer.weight.copy_(torch.from_numpy(w))
            layer.bias.copy_(torch.from_numpy(b))
    obs = (np.random.default_rng(1).random((7, 20, 32)) < 0.2).astype(np.float32)
    with torch.no_grad():
        want = net(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(team.scores(obs), want, rtol=1e-5, atol=1e-5)


def test_sampled_team_is_batch_size_free(saved):
    team, game = marl_policy.load_policy(saved, seed=3)
    a = run_episodes(team, game, episodes=40, seed=9, batch=7)
    b = run_episodes(team, game, episodes=40, seed=9, batch=256)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def _copy(saved, tmp_path):
    dst = tmp_path / "copy"
    dst.mkdir()
    for name in ("model.npz", "model.json"):
        (dst / name).write_bytes((saved / name).read_bytes())
    return dst


def _refused(capsys, folder, match):
    capsys.readouterr()
    assert main(["eval", str(folder), "--episodes", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err


def test_missing_sidecar_is_refused(saved, tmp_path, capsys):
    d = _copy(saved, tmp_path)
    (d / "model.json").unlink()
    _refused(capsys, d, "no model.json sidecar")


@pytest.mark.parametrize("edit, match", [
    (lambda m: m.update(layers=[32, 16, 8, 4]), "5 action scores"),
    (lambda m: m.update(layers=[32, 17, 8, 5]), "w0 must be float32 (17, 32)"),
    (lambda m: m.update(format="other"), "format"),
    (lambda m: m.update(activation="gelu"), "activation"),
    (lambda m: m.pop("weights_sha256"), "missing"),
    (lambda m: m.update(weights_sha256="0" * 64), "SHA-256"),
    (lambda m: m["config"].update(observation="sensors16"), "inputs"),
])
def test_altered_sidecar_is_refused(saved, tmp_path, capsys, edit, match):
    d = _copy(saved, tmp_path)
    meta = json.loads((d / "model.json").read_text())
    edit(meta)
    (d / "model.json").write_text(json.dumps(meta))
    _refused(capsys, d, match)


def test_deep_json_sidecar_is_refused(saved, tmp_path, capsys):
    d = _copy(saved, tmp_path)
    deep = "[" * 100_000 + "]" * 100_000
    (d / "model.json").write_text('{"format": "pursuit-marl-policy", "x": ' + deep + "}")
    _refused(capsys, d, "not valid JSON")


def test_pickled_weights_never_run(saved, tmp_path, capsys):
    """An npz whose array is a pickle that would write a file when loaded: refused
    (the hash first; with a matching hash, numpy's allow_pickle=False), nothing written."""
    d = _copy(saved, tmp_path)
    marker = tmp_path / "pwned"

    class Boom:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    arr = np.empty(1, dtype=object)
    arr[0] = Boom()
    with open(d / "model.npz", "wb") as f:
        np.savez(f, w0=arr, b0=np.zeros(16, np.float32))
    _refused(capsys, d, "SHA-256")
    meta = json.loads((d / "model.json").read_text())
    meta["weights_sha256"] = marl_policy._sha256(d / "model.npz")
    (d / "model.json").write_text(json.dumps(meta))
    _refused(capsys, d, "model.npz")
    assert not marker.exists()


def test_config_errors_name_the_field(tmp_path, capsys):
    with pytest.raises(ValueError, match="lr must be"):
        marl.MarlConfig(lr=-1.0)
    with pytest.raises(ValueError, match="hidden"):
        marl.MarlConfig(hidden=(0,))
    with pytest.raises(ValueError, match="stage 0 changes"):
        marl.MarlConfig(curriculum=[{"fraction": 1.0, "game": {"n_predators": 5}}])
    capsys.readouterr()
    assert main(["baseline", "train", "mappo", "--out", str(tmp_path / "x"), "--set", "nope=1"]) == 2
    assert "unknown key" in capsys.readouterr().err
    assert main(["baseline", "train", "mappo", "--out", str(tmp_path / "x"),
                 "--warm-start", "greedy"]) == 2
    assert not (tmp_path / "x").exists()


def test_folder_messages_suggest_what_works(saved, tmp_path, capsys):
    """A finished folder is not offered --resume (which would refuse it); an unfinished one is."""
    capsys.readouterr()
    assert main(["baseline", "train", "mappo", "--out", str(saved)]) == 2
    err = capsys.readouterr().err
    assert "finished run" in err and "--resume" not in err
    assert main(["baseline", "train", "mappo", "--out", str(saved), "--resume"]) == 2
    assert "finished run" in capsys.readouterr().err
    (tmp_path / "u").mkdir()
    (tmp_path / "u" / "checkpoint.pt").write_bytes(b"x")
    assert main(["baseline", "train", "mappo", "--out", str(tmp_path / "u")]) == 2
    assert "continue it with --resume" in capsys.readouterr().err
