"""Run folders: the lock, resume rules, checkpoints on signals, recovery from a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evolution import runfolder
from evolution.network import NetworkSpec
from evolution.run import evolve, metrics_csv
from evolution.trainer import EvolveConfig
from pursuit.cli import main

TINY = ["--population", "16", "--descriptors", "20", "--final-episodes", "1", "--eval-episodes",
        "1", "--no-gif", "--no-progress"]


def cfg(**kw):
    return EvolveConfig(**{**dict(generations=6, population=16, checkpoint_every=2, final_episodes=1,
                                  network=NetworkSpec(n_descriptors=20)), **kw})


def files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name != runfolder.LOCK_FILE}


def rc_err(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    return rc, err


def one_line(capsys, argv, match):
    rc, err = rc_err(capsys, argv)
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert match in err, err
    return err


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "done"
    assert main(["evolve", "--out", str(out), "--generations", "6", "--checkpoint-every", "2",
                 *TINY]) == 0
    return out


def test_resume_finished_run_without_checkpoint_keeps_results(finished, tmp_path, capsys):
    out = tmp_path / "copy"
    out.mkdir()
    for name, data in files(finished).items():
        (out / name).write_bytes(data)
    (out / "checkpoint.npz").unlink()
    before = files(out)
    one_line(capsys, ["evolve", "--resume", str(out)], "checkpoint.npz is missing")
    assert files(out) == before


def test_resume_finished_run_is_refused_unless_extended(finished, tmp_path, capsys):
    out = tmp_path / "copy"
    out.mkdir()
    for name, data in files(finished).items():
        (out / name).write_bytes(data)
    before = files(out)
    one_line(capsys, ["evolve", "--resume", str(out)], "finished at generation 6")
    assert files(out) == before
    # extending it is allowed and keeps the first 6 rows
    assert main(["evolve", "--resume", str(out), "--generations", "8", "--no-gif",
                 "--no-progress", "--eval-episodes", "1"]) == 0
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 9 and rows[:7] == before["metrics.csv"].decode().splitlines()


def test_resume_keeps_saved_target_and_refuses_conflicting_flags(tmp_path, capsys):
    out = tmp_path / "run"
    evolve(cfg(generations=8), out, progress=False, gif=False, eval_episodes=1, stop_after=2)
    saved = (out / "config.json").read_bytes()
    for flag in (["--seed", "3"], ["--method", "total"], ["--grid-size", "12"], ["--paper"],
                 ["--out", str(tmp_path / "elsewhere")], ["--mutation-rate", "0.5"]):
        one_line(capsys, ["evolve", "--resume", str(out), *flag], "resume")
        assert (out / "config.json").read_bytes() == saved
    assert not (tmp_path / "elsewhere").exists()
    # a typed flag that agrees with the saved run is fine; no --generations: the saved 8
    assert main(["evolve", "--resume", str(out), "--seed", "0", "--no-gif", "--no-progress",
                 "--eval-episodes", "1"]) == 0
    assert json.loads((out / "config.json").read_text())["generations"] == 8
    assert len((out / "metrics.csv").read_text().splitlines()) == 9


def test_paper_with_a_contradicting_flag_is_an_error(tmp_path, capsys):
    one_line(capsys, ["evolve", "--paper", "--mutation-rate", "0.5", "--out",
                      str(tmp_path / "p")], "--paper")
    assert not (tmp_path / "p").exists()


def test_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    with runfolder.locked(out):
        one_line(capsys, ["evolve", "--out", str(out), "--generations", "2", *TINY], "in use")
        one_line(capsys, ["evolve", "--resume", str(out)], "nothing to resume")
    assert sorted(os.listdir(out)) == [runfolder.LOCK_FILE]


def test_kill_during_config_write_leaves_a_usable_folder(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / ".config.json.x1y2.tmp").write_text('{"meth')  # the half-written temp of a kill
    assert main(["evolve", "--out", str(out), "--generations", "2", "--checkpoint-every", "1",
                 *TINY]) == 0
    assert not [n for n in os.listdir(out) if n.endswith(".tmp")]
    assert (out / "summary.json").exists()
    # a run killed before its first checkpoint (config.json alone) may start again
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "config.json").write_text((out / "config.json").read_text())
    assert main(["evolve", "--out", str(lone), "--generations", "2", *TINY]) == 0


def test_sigterm_checkpoints_and_resumes_identically(tmp_path, monkeypatch):
    import evolution.run as R

    out = tmp_path / "run"
    config = cfg(generations=100_000, checkpoint_every=0)
    step = R.Evolution.step

    def step_then_signal(self):
        row = step(self)
        if self.generation == 7:  # a signal in the middle of a generation's work
            os.kill(os.getpid(), signal.SIGTERM)
        return row

    monkeypatch.setattr(R.Evolution, "step", step_then_signal)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(runfolder.RunInterrupted) as exc:
        evolve(config, out, progress=False, gif=False, eval_episodes=1)
    monkeypatch.undo()
    assert exc.value.exit_code == 128 + signal.SIGTERM
    assert f"pursuit evolve --resume {out}" in exc.value.message
    with np.load(out / "checkpoint.npz") as z:
        g = int(z["generation"])
    assert g == 7
    text = (out / "metrics.csv").read_text()
    assert len(text.splitlines()) == g + 1
    alone = evolve(config, None, progress=False, gif=False, eval_episodes=1, stop_after=g)
    assert text == metrics_csv(alone.metrics, alone.cost)
    assert signal.getsignal(signal.SIGTERM) == before  # handlers put back


def test_a_second_process_is_refused_and_ctrl_c_checkpoints(tmp_path):
    """A folder another process holds is refused at once (the lock held here); Ctrl-C
    (SIGINT, sent at a fixed point of the run: ``PURSUIT_TEST_KILL_AT``) finishes the
    generation, checkpoints and exits 130."""
    from pursuit_common.atomic import KILL_VARIABLE

    out = tmp_path / "run"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": os.getcwd()}
    argv = [sys.executable, "-m", "pursuit.cli", "evolve", "--out", str(out), "--generations",
            "1000000", "--checkpoint-every", "0", *TINY]
    with runfolder.locked(out):
        second = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 2, second.stderr
    assert "in use" in second.stderr and "Traceback" not in second.stderr
    assert sorted(os.listdir(out)) == [runfolder.LOCK_FILE]
    first = subprocess.run(argv, env={**env, KILL_VARIABLE: "config.json:1:SIGINT"},
                           capture_output=True, text=True, timeout=300)
    assert first.returncode == 130, first.stderr
    err = first.stderr
    assert "resume with: pursuit evolve --resume" in err and "Traceback" not in err
    assert (out / "checkpoint.npz").exists() and (out / "metrics.csv").exists()


@pytest.mark.parametrize("damage", ["truncated", "missing"])
def test_lost_config_is_recovered_from_the_checkpoint(tmp_path, damage):
    out = tmp_path / "run"
    evolve(cfg(), out, progress=False, gif=False, eval_episodes=1, stop_after=2)
    good = (out / "config.json").read_text()
    if damage == "truncated":
        (out / "config.json").write_text(good[: len(good) // 2])
    else:
        (out / "config.json").unlink()
    assert main(["evolve", "--resume", str(out), "--no-gif", "--no-progress",
                 "--eval-episodes", "1"]) == 0
    assert json.loads((out / "config.json").read_text()) == json.loads(good)
    whole = evolve(cfg(), None, progress=False, gif=False, eval_episodes=1, stop_after=6)
    assert (out / "metrics.csv").read_text() == metrics_csv(whole.metrics, whole.cost)


@pytest.mark.slow
@pytest.mark.parametrize("name,k", [("checkpoint.npz", 3), ("metrics.csv", 2),
                                    ("config.json", 1)])
def test_kill_9_then_resume_is_byte_identical(tmp_path, name, k):
    """SIGKILL at the worst moment of the k-th write of ``name`` (its temp file complete, not
    yet renamed; ``PURSUIT_TEST_KILL_AT``): the lock dies with the process, the debris is
    cleaned, and --resume gives exactly the uninterrupted metrics.csv."""
    from pursuit_common.atomic import KILL_VARIABLE

    out = tmp_path / "run"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": os.getcwd(),
           KILL_VARIABLE: f"{name}:{k}"}
    gens = ["--generations", "30", "--checkpoint-every", "7"]
    p = subprocess.run([sys.executable, "-m", "pursuit.cli", "evolve", "--out", str(out),
                        *gens, *TINY], env=env, capture_output=True, timeout=600)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert [n for n in os.listdir(out) if n.startswith(f".{name}.") and n.endswith(".tmp")]
    if name == "config.json":  # killed before anything but the temp: a fresh start again
        argv = ["evolve", "--out", str(out), *gens, *TINY]
    else:
        argv = ["evolve", "--resume", str(out), "--no-gif", "--no-progress", "--eval-episodes", "1"]
    assert main(argv) == 0
    config = EvolveConfig.from_dict(json.loads((out / "config.json").read_text()))
    whole = evolve(config, None, progress=False, gif=False, eval_episodes=1, stop_after=30)
    assert (out / "metrics.csv").read_text() == metrics_csv(whole.metrics, whole.cost)
    assert not [n for n in os.listdir(out) if n.endswith(".tmp")]
