"""Keep numba's on-disk cache honest across the project's packages.

numba re-validates a cached function only against its *own* source file's
timestamp, but our kernels call and inline kernels from other files (the GA's
episode loop inlines the game's step). After an edit or upgrade of one file,
a dependent cache would silently run old code. So: hash the source of every
project package that compiles with numba, and when the hash differs from the
one recorded beside the caches, delete those caches before anything loads them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGES = ("pursuit_env", "evolution", "baselines")
_MARKER = ".numba-source-hash"


def ensure_fresh() -> None:
    """Drop every project numba cache if any project source file changed."""
    root = Path(__file__).resolve().parent.parent
    files = sorted(p for pkg in _PACKAGES for p in (root / pkg).rglob("*.py")
                   if "__pycache__" not in p.parts)
    h = hashlib.sha1()
    for p in files:
        h.update(p.relative_to(root).as_posix().encode())
        try:
            h.update(p.read_bytes())
        except OSError:
            continue
    digest = h.hexdigest()
    marker = Path(__file__).resolve().parent / "__pycache__" / _MARKER
    try:
        if marker.exists() and marker.read_text() == digest:
            return
        for pkg in _PACKAGES:
            for cache in (root / pkg).rglob("__pycache__/*.nb[ic]"):
                cache.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(digest)
    except OSError:
        # A read-only install: numba then cannot write caches either.
        pass
