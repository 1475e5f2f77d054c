"""Keep numba's on-disk cache honest across packages.

numba re-validates a cached function only against its *own* source file's
timestamp, but kernels call and inline kernels from other files (the GA's
episode loop inlines the game's step). After an edit or upgrade of one file,
a dependent cache would silently run old code. So each package that compiles
with numba registers itself (:func:`register`, from its ``__init__``, before any
of its kernels loads) with the packages its kernels call into; its caches are
deleted whenever the hash of its own and those packages' sources differs from the
one recorded beside them. This module names no package: the packages name
themselves and what lies below them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_MARKER = ".numba-source-hash"
#: Registered package name -> its folder.
_FOLDERS: dict[str, Path] = {}


def _sources(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _digest(folders: list[Path]) -> str:
    h = hashlib.sha1()
    for folder in folders:
        for p in _sources(folder):
            h.update(f"{folder.name}/{p.relative_to(folder).as_posix()}".encode())
            try:
                h.update(p.read_bytes())
            except OSError:
                continue
    return h.hexdigest()


def register(name: str, init_file: str, depends: tuple[str, ...] = ()) -> None:
    """Register package ``name`` (its ``__init__.py`` is ``init_file``) whose kernels call
    into the already registered packages ``depends``; drop its numba caches if any of
    those sources changed since they were written."""
    folder = Path(init_file).resolve().parent
    _FOLDERS[name] = folder
    missing = [d for d in depends if d not in _FOLDERS]
    if missing:
        raise RuntimeError(f"numba_cache.register({name!r}): register {missing} first")
    digest = _digest([_FOLDERS[d] for d in depends] + [folder])
    marker = folder / "__pycache__" / _MARKER
    try:
        if marker.exists() and marker.read_text() == digest:
            return
        for cache in folder.rglob("__pycache__/*.nb[ic]"):
            cache.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(digest)
    except OSError:
        # A read-only install: numba then cannot write caches either.
        pass
