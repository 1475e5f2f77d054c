"""MARL runs that must fail in one line (exit code 2) or finish what they started.

- A tampered ``checkpoint.pt`` (ten field-by-field cases), an iteration beyond the
  run's budget and a saved world with a predator off the grid: one line, exit 2,
  nothing trained.
- Sizes that would not fit in memory (QMIX's replay memory and sample, a curriculum
  stage of 10**6 cycles): refused before anything is allocated or written.
- Resume reads the folder's own config.json: the command the interrupted run prints
  continues a run started with non-default flags; a changed setting is refused by
  name; ``--set threads`` may change.
- A run killed after model.json was written is resumed to its reward.png.
- Nothing lands in the working directory (BenchMARL's config.pkl folders, loggers).
"""

from __future__ import annotations

import json
import shutil

import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from cli_helpers import interrupt_at  # noqa: E402

from pursuit.cli import main  # noqa: E402

pytestmark = [pytest.mark.marl]

#: Three iterations of 4 worlds x 20 steps x 20 predators, started with flags off their
#: defaults (seed, a game option, curriculum, network sizes).
FLAGS = ["--timesteps", "4800", "--n-worlds", "4", "--seed", "3", "--reward-eat", "2",
         "--curriculum", "random-ties", "--no-progress", "--set", "minibatch_frames=40",
         "--set", "eval_every=1", "--set", "eval_episodes=4", "--set", "final_episodes=8",
         "--set", "hidden=[8]", "--set", "critic_hidden=[8]", "--set", "checkpoint_seconds=1e6"]


_interrupt_at = interrupt_at


@pytest.fixture(scope="module")
def cut(tmp_path_factory):
    """A run stopped by SIGINT after its first iteration, and the line it printed."""
    out = tmp_path_factory.mktemp("cut") / "run"
    mp = pytest.MonkeyPatch()
    _interrupt_at(mp, 1)
    try:
        import contextlib
        import io

        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(["baseline", "train", "mappo", "--out", str(out), *FLAGS]) == 130
    finally:
        mp.undo()
    assert (out / "checkpoint.pt").is_file() and not (out / "model.npz").exists()
    return out, err.getvalue()


def _copy(cut, tmp_path):
    dst = tmp_path / "run"
    shutil.copytree(cut[0], dst)
    return dst


def _resume(folder, capsys, *extra):
    capsys.readouterr()
    rc = main(["baseline", "train", "mappo", "--out", str(folder), "--resume", "--no-progress", *extra])
    return rc, capsys.readouterr().err.strip()


def _nan_weight(ck):
    sd = ck["experiment"]["loss_agents"]
    k = next(k for k, v in sd.items() if torch.is_tensor(v) and v.is_floating_point() and v.numel())
    sd[k] = sd[k].clone()
    sd[k].view(-1)[0] = float("nan")


TAMPERED = {
    "iteration of the wrong type": (lambda ck: ck.update(iteration="1"), "'iteration' must be a int"),
    "iteration a bool": (lambda ck: ck.update(iteration=True), "'iteration' must be a int"),
    "iteration beyond the budget": (lambda ck: ck.update(iteration=10**6), "iteration must be in 1..3"),
    "torch rng of the wrong size": (lambda ck: ck.update(torch_rng=torch.zeros(7, dtype=torch.uint8)),
                                    "torch_rng must be a torch.uint8 tensor"),
    "torch rng of the wrong type": (lambda ck: ck.update(torch_rng=ck["torch_rng"].float()),
                                    "torch_rng must be a torch.uint8 tensor"),
    "empty experiment": (lambda ck: ck.update(experiment={}), "experiment state lacks"),
    "empty optimizers": (lambda ck: ck.update(optimizers={}), "optimizers['agents'] must hold"),
    "NaN weights": (_nan_weight, "holds non-finite values"),
    "cost field missing": (lambda ck: ck["cost"].pop("cpu_seconds"), "cost 'cpu_seconds' must be"),
    "cost field of the wrong type": (lambda ck: ck["cost"].update(wall_seconds="1"),
                                     "cost 'wall_seconds' must be"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(TAMPERED))
def test_tampered_checkpoint_is_refused_in_one_line(case, cut, tmp_path, capsys):
    d = _copy(cut, tmp_path)
    ck = torch.load(d / "checkpoint.pt", weights_only=True)
    edit, match = TAMPERED[case]
    edit(ck)
    torch.save(ck, d / "checkpoint.pt")
    rc, err = _resume(d, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and match in err, err
    assert not (d / "model.npz").exists()


@pytest.mark.slow
def test_world_off_the_grid_is_refused(cut, tmp_path, capsys):
    d = _copy(cut, tmp_path)
    ck = torch.load(d / "checkpoint.pt", weights_only=True)
    ck["world"]["predators"][0, 0] = torch.tensor([99, -5])
    torch.save(ck, d / "checkpoint.pt")
    rc, err = _resume(d, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "outside the grid" in err, err


@pytest.mark.parametrize("sets, match", [
    (["--set", "buffer_frames=100000000"], "buffer_frames 100,000,000 needs about"),
    (["--set", "batch_frames=1000000", "--set", "buffer_frames=1000000"], "batch_frames 1,000,000"),
    (["--set", "batch_frames=512", "--set", "buffer_frames=256"], "at most buffer_frames"),
])
def test_qmix_sizes_beyond_memory_are_refused(sets, match, tmp_path, capsys):
    assert main(["baseline", "train", "qmix", "--out", str(tmp_path / "q"), *sets]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "q").exists()


def test_curriculum_stage_beyond_memory_is_refused(tmp_path, capsys):
    stages = json.dumps([{"fraction": 0.5, "game": {"max_cycles": 10**6}}, {"fraction": 0.5}])
    assert main(["baseline", "train", "mappo", "--out", str(tmp_path / "m"), "--curriculum", stages]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "curriculum stage 0" in err and "GiB" in err, err
    assert not (tmp_path / "m").exists()


@pytest.mark.slow
def test_the_printed_resume_command_continues_a_non_default_run(cut, tmp_path, capsys, monkeypatch):
    out, printed = cut
    hint = printed.split("resume with: ")[1].strip()
    assert hint == f"pursuit baseline train mappo --out {out} --resume"
    d = _copy(cut, tmp_path)
    # A changed setting is refused by name, before anything is trained.
    for extra, name in ((["--seed", "4"], "seed"), (["--reward-eat", "3"], "game"),
                        (["--set", "lr=0.01"], "lr")):
        rc, err = _resume(d, capsys, *extra)
        assert rc == 2 and len(err.splitlines()) == 1 and f"--resume: {name} is" in err, err
    monkeypatch.chdir(tmp_path)  # BenchMARL leaves nothing in the working directory
    argv = hint.replace(str(out), str(d)).split()[1:]
    assert main([*argv, "--no-progress", "--set", "threads=1"]) == 0
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["seed"] == 3 and cfg["game"] == {"reward_eat": 2} and cfg["hidden"] == [8]
    assert (d / "reward.png").is_file() and not (d / "checkpoint.pt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.slow
def test_a_run_killed_after_model_json_is_resumed_to_its_plot(cut, tmp_path, capsys, monkeypatch):
    d = _copy(cut, tmp_path)
    import baselines.marl_plot as plot

    real = plot.plot_rewards

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the process dies while drawing reward.png

    monkeypatch.setattr(plot, "plot_rewards", killed)
    rc, _ = _resume(d, capsys)
    assert rc == 130 and (d / "model.json").is_file() and not (d / "reward.png").exists()
    weights = (d / "model.npz").read_bytes()
    monkeypatch.setattr(plot, "plot_rewards", real)
    rc, err = _resume(d, capsys)
    assert rc == 0, err
    assert (d / "reward.png").is_file() and not (d / "checkpoint.pt").exists()
    assert (d / "model.npz").read_bytes() == weights
    rc, err = _resume(d, capsys)
    assert rc == 2 and "finished run" in err
