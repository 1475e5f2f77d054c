"""Inputs that were silently wrong or crashed: --set against the flags, an edited GA
config.json on --resume, oversized model.npz entries, Ctrl-C in a pooled sweep, a
chunk file without its best teams."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run

TINY_GA = ["--population", "16", "--descriptors", "20", "--final-episodes", "1",
           "--eval-episodes", "1", "--no-gif", "--no-progress"]
READINGS = ["experiment", "readings", "--runs", "2", "--chunk-runs", "1", "--generations", "1",
            "--readings", "literal", "--methods", "2d", "--no-progress", "--no-analysis"]




# -- --set against the flags ---------------------------------------------------------
@pytest.fixture
def marl_seen(monkeypatch):
    """``marl.train`` replaced by a stand-in that records the config it was given."""
    from baselines import marl

    seen = {}

    def fake_train(cfg, out, resume=False, progress=True):
        seen["cfg"] = cfg
        raise ValueError("STOP: stand-in")

    monkeypatch.setattr(marl, "train", fake_train)
    return seen


@pytest.fixture
def sb3_seen(monkeypatch):
    from baselines import sb3_agents

    seen = {}

    def fake_train(algo, timesteps, seed=0, **kw):
        seen.update(seed=seed, **kw)
        raise ValueError("STOP: stand-in")

    monkeypatch.setattr(sb3_agents, "train", fake_train)
    return seen


@pytest.mark.parametrize("argv, field, want", [
    (["--set", "seed=5"], "seed", 5),
    (["--seed", "7"], "seed", 7),
    (["--set", "seed=5", "--seed", "5"], "seed", 5),
    ([], "seed", 0),
    (["--set", "n_worlds=3"], "n_worlds", 3),
    (["--set", "agent_steps=9600"], "agent_steps", 9600),
    (["--timesteps", "9600"], "agent_steps", 9600),
])
def test_marl_set_is_honoured(tmp_path, capsys, marl_seen, argv, field, want):
    rc, err = run(capsys, ["baseline", "train", "mappo", "--out", str(tmp_path / "m"),
                           "--no-progress", *argv])
    assert rc == 2 and "STOP: stand-in" in err, err
    assert getattr(marl_seen["cfg"], field) == want


@pytest.mark.parametrize("algo", ["mappo", "ppo"])
@pytest.mark.parametrize("argv, named", [
    (["--set", "seed=5", "--seed", "3"], "--seed"),
    (["--set", "n_worlds=3", "--n-worlds", "4"], "--n-worlds"),
])
def test_a_set_that_contradicts_a_flag_is_refused(tmp_path, capsys, marl_seen, sb3_seen, algo,
                                                  argv, named):
    out = tmp_path / "m"
    rc, err = run(capsys, ["baseline", "train", algo, "--out", str(out), "--no-progress", *argv])
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert "conflicts with" in err and named in err and "STOP" not in err, err
    assert not out.exists()


def test_marl_timesteps_against_set_agent_steps(tmp_path, capsys, marl_seen):
    rc, err = run(capsys, ["baseline", "train", "qmix", "--out", str(tmp_path / "q"),
                           "--timesteps", "4800", "--set", "agent_steps=9600"])
    assert rc == 2 and "--set agent_steps=9600 conflicts with --timesteps 4800" in err, err


def test_sb3_set_seed_and_n_worlds_reach_the_trainer(tmp_path, capsys, sb3_seen):
    rc, err = run(capsys, ["baseline", "train", "ppo", "--out", str(tmp_path / "p"),
                           "--set", "seed=5", "--set", "n_worlds=3", "--no-progress"])
    assert rc == 2 and "STOP: stand-in" in err, err
    assert sb3_seen["seed"] == 5 and sb3_seen["n_worlds"] == 3


# -- GA --resume with an edited config.json -------------------------------------------
@pytest.fixture(scope="module")
def stopped(tmp_path_factory) -> Path:
    from evolution.network import NetworkSpec
    from evolution.run import evolve
    from evolution.trainer import EvolveConfig

    out = tmp_path_factory.mktemp("ga") / "run"
    evolve(EvolveConfig(generations=6, population=16, checkpoint_every=2, final_episodes=1,
                        network=NetworkSpec(n_descriptors=20)),
           out, progress=False, gif=False, eval_episodes=1, stop_after=2)
    return out


@pytest.mark.parametrize("edit, named", [
    (lambda d: d.update(population=-5), "population"),
    (lambda d: d.update(bogus_option=1), "bogus_option"),
    (lambda d: d["operators"].update(mutation_rate=7.0), "mutation_rate"),
    (lambda d: d.update(episodes_per_generation="many"), "episodes_per_generation"),
])
def test_resume_with_an_edited_config_is_refused_by_name(stopped, tmp_path, capsys, edit, named):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(stopped, out)
    d = json.loads((out / "config.json").read_text())
    edit(d)
    text = json.dumps(d)
    (out / "config.json").write_text(text)
    rc, err = run(capsys, ["evolve", "--resume", str(out), "--no-gif", "--no-progress"])
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert named in err and "config.json" in err, err
    assert (out / "config.json").read_text() == text  # not replaced from the checkpoint


# -- model.npz entries ------------------------------------------------------------------
def _npz(path: Path, arrays: dict[str, np.ndarray], compress: bool = False) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED) as z:
        for name, a in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, a, allow_pickle=False)
            z.writestr(name + ".npy", buf.getvalue())


@pytest.fixture
def bytes_read(monkeypatch):
    """Count the uncompressed bytes read from any zip entry."""
    count = [0]
    real = zipfile.ZipExtFile.read

    def counting(self, n=-1):
        data = real(self, n)
        count[0] += len(data)
        return data

    monkeypatch.setattr(zipfile.ZipExtFile, "read", counting)
    return count


WANT = {"w0": ((16, 32), "float32"), "b0": ((16,), "float32")}


def test_an_oversized_entry_is_refused_from_the_directory(tmp_path, bytes_read):
    from baselines.model_files import check_npz_arrays

    path = tmp_path / "model.npz"
    _npz(path, {"w0": np.zeros((4096, 4096), np.float32), "b0": np.zeros(16, np.float32)},
         compress=True)  # 64 MiB of zeros, a few KB on disk
    bytes_read[0] = 0
    with pytest.raises(ValueError, match=r"entry w0 is 67,108,9\d\d bytes; float32 \(16, 32\)"):
        check_npz_arrays(path, WANT)
    assert bytes_read[0] < 1 << 16  # nothing decompressed but the header, at most


def test_a_header_that_lies_about_the_shape_is_refused(tmp_path, bytes_read):
    from baselines.model_files import check_npz_arrays

    path = tmp_path / "model.npz"
    _npz(path, {"w0": np.zeros((32, 16), np.float32), "b0": np.zeros(16, np.float64)})
    with pytest.raises(ValueError, match=r"w0 must be float32 \(16, 32\), got float32 \(32, 16\)"):
        check_npz_arrays(path, WANT)
    _npz(path, {"w0": np.zeros((16, 32), np.float32), "b0": np.zeros(16, np.float64)})
    with pytest.raises(ValueError, match="b0 must be float32"):
        check_npz_arrays(path, WANT)
    _npz(path, {"w0": np.zeros((16, 32), np.float32)})
    with pytest.raises(ValueError, match="holds arrays"):
        check_npz_arrays(path, WANT)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable weights archive"):
        check_npz_arrays(tmp_path / "junk.npz", WANT)
    _npz(path, {"w0": np.ones((16, 32), np.float32), "b0": np.zeros(16, np.float32)})
    check_npz_arrays(path, WANT)  # the right arrays pass


# -- Ctrl-C in a pooled sweep, chunks without best teams ----------------------------------
def test_ctrl_c_in_a_pooled_sweep_exits_130(tmp_path, capsys, monkeypatch):
    """The interruption reaches the driver while the pool runs (here: as the first chunk
    is written); the workers are stopped and the command exits 130, no traceback."""
    from evolution.experiments import sweep

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "atomic_savez", interrupted)
    rc, err = run(capsys, [*READINGS, "--out", str(tmp_path / "r"), "--workers", "2"])
    assert rc == 130, err
    assert "Traceback" not in err and "AttributeError" not in err and "interrupted" in err, err


def test_a_chunk_without_best_team_is_redone_or_named(tmp_path, capsys):
    out = tmp_path / "r"
    assert run(capsys, [*READINGS, "--out", str(out)])[0] == 0
    chunk = sorted((out / "chunks").rglob("*.npz"))[0]
    with np.load(chunk, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files if k != "best_team"}
    np.savez(chunk, **data)
    from evolution.experiments.readings import ReadingsSweep, reading_settings
    from evolution.experiments.sweep import SweepSpec

    spec = json.loads((out / "sweep.json").read_text())
    sw = ReadingsSweep(out, SweepSpec(**{k: spec[k] for k in (
        "runs", "generations", "seed", "chunk_runs", "snapshots", "checkpoint_every", "base")}),
        reading_settings("literal", "2d"))
    with pytest.raises(ValueError, match=r"is missing 'best_team'.*delete it"):
        sw.load(sw.settings[0])
    assert not any(sw.is_done(t) and sw.chunk_path(t) == chunk for t in sw.tasks())
    rc, err = run(capsys, [*READINGS[:-1], "--out", str(out)])  # with the analysis
    assert rc == 0, err
    with np.load(chunk, allow_pickle=False) as z:
        assert "best_team" in z.files
