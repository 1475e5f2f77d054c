"""Atomic files get the umask's mode and a durable rename; Ray and OpenMP defaults."""

from __future__ import annotations

import os
import stat

import pytest

from evolution.experiments.executors import local_ray_options
from pursuit_common import atomic
from pursuit_env import threads


@pytest.mark.parametrize("umask, want", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_take_the_umask_mode(tmp_path, umask, want):
    old = os.umask(umask)
    try:
        atomic.atomic_write_text(tmp_path / "a.txt", "x")
        atomic.atomic_savez(tmp_path / "b.npz", x=[1])
        with open(tmp_path / "plain.txt", "w") as f:  # what open() gives, for comparison
            f.write("x")
    finally:
        os.umask(old)
    for name in ("a.txt", "b.npz", "plain.txt"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == want, name


def test_folder_is_fsynced_after_the_rename(tmp_path, monkeypatch):
    seen = []
    real = atomic.fsync_dir
    monkeypatch.setattr(atomic, "fsync_dir", lambda p: (seen.append(os.listdir(p)), real(p)))
    atomic.atomic_write_text(tmp_path / "c.txt", "x")
    assert seen == [["c.txt"]]  # called once, after the temp file became c.txt


def test_local_ray_is_private(monkeypatch):
    monkeypatch.delenv("RAY_AUTH_MODE", raising=False)
    opts = local_ray_options(3, "2.40.0")
    assert opts["num_cpus"] == 3
    assert not opts["include_dashboard"] and "RAY_AUTH_MODE" not in os.environ  # too old
    local_ray_options(1, "2.52.1")
    assert os.environ["RAY_AUTH_MODE"] == "token"
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # the user's own choice stays
    local_ray_options(1, "2.60.0")
    assert os.environ["RAY_AUTH_MODE"] == "disabled"


def test_openmp_waits_passively_unless_told(monkeypatch):
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.setenv("KMP_BLOCKTIME", "200")
    assert threads.configure() == {"OMP_WAIT_POLICY": "PASSIVE", "KMP_BLOCKTIME": "200"}
