"""``examples/rllib_ppo.py`` stops: after iterations that sample nothing (a clear
one-line error, non-zero exit) and on SIGINT / SIGTERM (checkpoint saved, exit
130 / 143), within a bounded time and with no Ray process left behind.
Skipped without ray[rllib]."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

pytestmark = [pytest.mark.ray, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
GAME = {"grid_size": 7, "n_predators": 4, "max_cycles": 5, "observation": "sensors16"}
# One env runner asked for far more steps per round than it can sample in the
# 1-second sample timeout: every round returns nothing (0 agent-steps).
STALLING = ["--timesteps", "10000000", "--env-runners", "1", "--sample-timeout", "1",
            "--set", "train_batch_size=200000", "--set", "minibatch_size=1000"]


def _ray_processes(mark: str) -> list[int]:
    """Live processes that inherited the run's marker (the driver, Ray's servers, workers)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if f"PURSUIT_TEST_MARK={mark}".encode() in (d / "environ").read_bytes():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def _start(tmp_path: Path, *argv: str) -> tuple[subprocess.Popen, str]:
    (tmp_path / "game.json").write_text(json.dumps(GAME))
    mark = uuid.uuid4().hex
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PURSUIT_TEST_MARK": mark,
           "RAY_ADDRESS": "", "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, str(ROOT / "examples" / "rllib_ppo.py"), *argv,
                             "--config", str(tmp_path / "game.json"), "--out",
                             str(tmp_path / "out")], env=env, cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return proc, mark


def _no_ray_left(mark: str) -> None:
    deadline = time.monotonic() + 120  # ray.shutdown has returned; only a bound on a hang
    while _ray_processes(mark) and time.monotonic() < deadline:
        time.sleep(0.5)
    left = _ray_processes(mark)
    for pid in left:  # never leave them to other tests
        os.kill(pid, signal.SIGKILL)
    assert not left, f"Ray processes left behind: {left}"


def test_iterations_without_progress_stop_with_one_line(tmp_path):
    proc, mark = _start(tmp_path, *STALLING, "--max-stalled-iterations", "2")
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("rllib_ppo: error: 2 iterations in a row sampled no agent-step")
    assert "sample_timeout_s=1 s" in last and "--sample-timeout" in last
    assert out.count("iteration ") == 2
    assert not (tmp_path / "out" / "rllib.json").exists()
    _no_ray_left(mark)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_saves_the_checkpoint_and_exits_cleanly(tmp_path, signum):
    proc, mark = _start(tmp_path, *STALLING, "--max-stalled-iterations", "1000")
    try:
        line = proc.stdout.readline()  # the first iteration is done: training is under way
        assert line.startswith("iteration 1:"), line + proc.stderr.read()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=90)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signum, err
    last = err.strip().splitlines()[-1]
    name = signal.Signals(signum).name
    assert last.startswith(f"rllib_ppo: stopped by {name} after iteration "), last
    meta = json.loads((tmp_path / "out" / "rllib.json").read_text())
    assert meta["interrupted"] == name and (tmp_path / "out" / "checkpoint").is_dir()
    _no_ray_left(mark)
