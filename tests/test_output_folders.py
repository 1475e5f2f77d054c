"""Every trainer and experiment claims its --out like ``pursuit evolve``: another program's
or a user's folder is refused in one line and left byte for byte and mtime for mtime as
it was; a folder another run holds is refused at once (the lock held here, no sleeps)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run

from pursuit.cli import main

TINY_GA = ["--population", "16", "--descriptors", "20", "--final-episodes", "1",
           "--eval-episodes", "1", "--no-gif", "--no-progress"]

#: Each trainer / experiment, as the argv that would write into ``OUT`` (small budgets, so
#: a wrongly accepted command would still end soon).
COMMANDS = {
    "ppo": ["baseline", "train", "ppo", "--timesteps", "400", "--n-worlds", "1", "--set",
            "n_steps=20", "--set", "batch_size=100", "--warm-start", "none", "--no-progress"],
    "dqn": ["baseline", "train", "dqn", "--timesteps", "400", "--n-worlds", "1",
            "--no-progress"],
    "mappo": ["baseline", "train", "mappo", "--timesteps", "4800", "--n-worlds", "2",
              "--no-progress"],
    "ippo": ["baseline", "train", "ippo", "--timesteps", "4800", "--n-worlds", "2",
             "--no-progress"],
    "qmix": ["baseline", "train", "qmix", "--timesteps", "4800", "--n-worlds", "2",
             "--no-progress"],
    "evolve": ["evolve", "--generations", "2", *TINY_GA],
    "readings": ["experiment", "readings", "--runs", "1", "--generations", "1", "--readings",
                 "literal", "--methods", "2d", "--no-progress", "--no-analysis"],
}




def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder`` (the folder too): its bytes (files) and mtime."""
    out = {".": ("dir", folder.stat().st_mtime_ns)}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(folder))] = (p.read_bytes() if p.is_file() else "dir",
                                           st.st_mtime_ns, st.st_mode)
    return out


def _marl_folder(d: Path, algo: str) -> Path:
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"algo": algo, "seed": 0, "n_worlds": 2}))
    (d / "model.json").write_text(json.dumps({"format": "pursuit-marl-policy", "version": 1,
                                              "algo": algo, "layers": []}))
    np.savez(d / "model.npz", w0=np.zeros((3, 2), np.float32))
    (d / "metrics.csv").write_text("iteration,agent_steps\n1,4000\n")
    (d / "summary.json").write_text(json.dumps({"algo": algo, "seed": 0}))
    (d / "reward.png").write_bytes(b"\x89PNG marl")
    (d / "checkpoint.pt").write_bytes(b"torch checkpoint")
    return d


def _sb3_folder(d: Path, algo: str) -> Path:
    (d / "tb" / f"{algo}_1").mkdir(parents=True)
    (d / "tb" / f"{algo}_1" / "events.out.tfevents.1").write_bytes(b"events")
    (d / "model.zip").write_bytes(b"PK sb3 model")
    (d / "model.json").write_text(json.dumps({"algo": algo, "stable_baselines3": "2.3.2"}))
    (d / "metrics.csv").write_text("agent_steps,team_reward\n400,1.0\n")
    return d


def _user_folder(d: Path) -> Path:
    d.mkdir(parents=True)
    for name in ("config.json", "metrics.csv", "summary.json", "reward.png", "model.npz",
                 "model.json"):
        (d / name).write_text(f"the user's own {name}\n")
    return d


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("others")
    ga = root / "ga"
    assert main(["evolve", "--out", str(ga), "--generations", "2", "--checkpoint-every", "1",
                 *TINY_GA]) == 0
    return {"ga": ga, "mappo": _marl_folder(root / "mappo", "mappo"),
            "qmix": _marl_folder(root / "qmix", "qmix"), "ppo": _sb3_folder(root / "ppo", "ppo"),
            "dqn": _sb3_folder(root / "dqn", "dqn"), "user": _user_folder(root / "user")}


def _foreign(command: str) -> list[str]:
    """The fixture folders that ``command`` did not write."""
    own = {"ppo": "ppo", "dqn": "dqn", "mappo": "mappo", "qmix": "qmix", "evolve": "ga"}
    return [k for k in ("ga", "mappo", "qmix", "ppo", "dqn", "user") if own.get(command) != k]


CASES = [(c, f, extra) for c in COMMANDS for f in _foreign(c)
         for extra in ([[], ["--force"]] if c in ("ppo", "dqn", "mappo", "ippo", "qmix")
                       else [[]])]


@pytest.mark.parametrize("command,folder,extra", CASES,
                         ids=[f"{c}-over-{f}{'-force' if e else ''}" for c, f, e in CASES])
def test_out_over_another_programs_or_a_users_folder_is_refused_untouched(
        folders, capsys, command, folder, extra):
    out = folders[folder]
    before = snapshot(out)
    rc, err = run(capsys, [*COMMANDS[command], "--out", str(out), *extra])
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(out) in err
    assert snapshot(out) == before


@pytest.mark.parametrize("command", ["mappo", "ippo", "qmix", "ppo", "evolve", "readings"])
def test_a_user_file_of_another_name_is_refused_too(tmp_path, capsys, command):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "README.txt").write_text("mine\n")
    before = snapshot(out)
    rc, err = run(capsys, [*COMMANDS[command], "--out", str(out)])
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert "README.txt" in err
    assert snapshot(out) == before


@pytest.mark.parametrize("holder", ["evolve", "mappo"])
@pytest.mark.parametrize("command", ["mappo", "qmix", "ppo", "evolve"])
def test_a_folder_another_run_holds_is_refused_at_once(tmp_path, capsys, holder, command):
    """The lock is held here (as a running ``pursuit evolve`` or MARL run holds it)."""
    from baselines.run_folders import program
    from evolution.runfolder import PROGRAM
    from pursuit_common.runfolder import locked

    out = tmp_path / "busy"
    with locked(out, PROGRAM if holder == "evolve" else program(holder)):
        rc, err = run(capsys, [*COMMANDS[command], "--out", str(out)])
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert "in use by another run" in err and f"pid {os.getpid()}" in err, err
        assert sorted(os.listdir(out)) == [".lock"]


def test_resume_of_another_learners_folder_is_refused(folders, capsys):
    out = folders["qmix"]
    before = snapshot(out)
    rc, err = run(capsys, [*COMMANDS["mappo"], "--out", str(out), "--resume"])
    assert rc == 2 and "did not write" in err, err
    assert snapshot(out) == before


def test_own_leftovers_are_cleaned_and_kept_apart(tmp_path):
    """Under the lock a learner removes only its own atomic-write debris."""
    from baselines.run_folders import program
    from pursuit_common.runfolder import locked

    mine, theirs = tmp_path / "mine", tmp_path / "theirs"
    mine.mkdir()
    theirs.mkdir()
    (mine / ".config.json.ab12cd.tmp").write_text("{")  # a MARL run killed while writing
    (theirs / ".model.tmp.zip").write_text("half")  # SB3's own temp name: not MARL's
    with locked(mine, program("mappo"), fresh=True):
        assert sorted(os.listdir(mine)) == [".lock"]
    with pytest.raises(ValueError, match=r"\.model\.tmp\.zip"):
        with locked(theirs, program("mappo"), fresh=True):
            pass
    assert sorted(os.listdir(theirs)) == [".model.tmp.zip"]
    with locked(theirs, program("ppo"), fresh=True):
        assert sorted(os.listdir(theirs)) == [".lock"]


@pytest.mark.ray
@pytest.mark.slow
@pytest.mark.parametrize("folder", ["ga", "mappo", "ppo", "user"])
def test_rllib_ppo_refuses_a_folder_it_did_not_write(folders, capsys, folder):
    """``examples/rllib_ppo.py --out`` claims its folder like every trainer: refused in one
    line before Ray starts, the folder untouched."""
    pytest.importorskip("ray.rllib")
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "examples" / "rllib_ppo.py"
    spec = importlib.util.spec_from_file_location("rllib_ppo_example", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = folders[folder]
    before = snapshot(out)
    capsys.readouterr()
    rc = example.main(["--timesteps", "100", "--env-runners", "0", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and str(out) in err, err
    assert snapshot(out) == before
