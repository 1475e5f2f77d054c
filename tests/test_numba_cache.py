"""The numba cache guard drops stale kernels in every folder numba caches into."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pursuit_common import numba_cache


def _package(root: Path, name: str) -> Path:
    pkg = root / name
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text(textwrap.dedent(f"""
        from pursuit_common.numba_cache import register
        register({name!r}, __file__)
        """))
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "kernel.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def plus_one(x):
            return x + 1
        """))
    (pkg / "helper.py").write_text("STEP = 1\n")
    return pkg


def test_subpath_is_numbas_own(tmp_path):
    from numba.core.caching import _CacheLocator

    src = tmp_path / "pkg" / "sub" / "kernel.py"
    assert numba_cache.cache_subpath(src.parent) == _CacheLocator.get_suitable_cache_subpath(
        str(src))


def test_numba_cache_dir_is_guarded(tmp_path, monkeypatch):
    """NUMBA_CACHE_DIR: the caches numba writes there are dropped after a source change."""
    pkg = _package(tmp_path, "nbguard_pkg")
    cache_root = tmp_path / "numba-cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_root), "NUMBA_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(tmp_path), os.getcwd()])}
    run = [sys.executable, "-c",
           "from nbguard_pkg.sub.kernel import plus_one; print(plus_one(41))"]
    assert subprocess.run(run, env=env, capture_output=True, text=True,
                          timeout=300).stdout.strip() == "42"
    cache = cache_root / numba_cache.cache_subpath(pkg / "sub")
    written = sorted(p.name for p in cache.glob("*.nb[ic]"))
    assert written, f"numba wrote no cache under {cache}: {list(cache_root.rglob('*'))}"
    assert not list((pkg / "sub").glob("__pycache__/*.nb[ic]"))  # NUMBA_CACHE_DIR comes first

    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", str(cache_root))
    numba_cache.register("nbguard_pkg", str(pkg / "__init__.py"))
    assert sorted(p.name for p in cache.glob("*.nb[ic]")) == written  # unchanged sources: kept
    (pkg / "helper.py").write_text("STEP = 2\n")  # another file of the package changes
    numba_cache.register("nbguard_pkg", str(pkg / "__init__.py"))
    assert not list(cache.glob("*.nb[ic]"))
    assert (cache / ".numba-source-hash").is_file()


@pytest.mark.parametrize("where", ["user-wide", "in-tree"])
def test_every_existing_cache_folder_is_checked(tmp_path, monkeypatch, where):
    """A cache left in a folder numba is not using now (the user-wide one of a read-only
    install, or the in-tree one before NUMBA_CACHE_DIR was set) is dropped too."""
    from numba.core import config

    pkg = _package(tmp_path, "nbguard_other")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "explicit"))
    sub = numba_cache.cache_subpath(pkg / "sub")
    stale = (tmp_path / "xdg" / "numba" / sub if where == "user-wide"
             else pkg / "sub" / "__pycache__")
    stale.mkdir(parents=True)
    (stale / "kernel.plus_one-5.py312.nbi").write_bytes(b"old index")
    (stale / "kernel.plus_one-5.py312.1.nbc").write_bytes(b"old code")
    (stale / "keep.txt").write_text("not numba's")
    numba_cache.register("nbguard_other", str(pkg / "__init__.py"))
    assert sorted(p.name for p in stale.iterdir()) == [".numba-source-hash", "keep.txt"]
    # the folder numba writes to now is marked, so its first caches are kept next time
    assert (tmp_path / "explicit" / sub / ".numba-source-hash").is_file()
