"""Keep numba's on-disk cache honest across packages, wherever numba keeps it.

numba re-validates a cached function only against its *own* source file, but
kernels call and inline kernels from other files (the GA's episode loop inlines
the game's step). After an edit or upgrade of one file, a dependent cache would
silently run old code. So each package that compiles with numba registers itself
(:func:`register`, from its ``__init__``, before any of its kernels loads) with
the packages its kernels call into; its caches are deleted whenever the hash of
its own and those packages' sources differs from the one recorded beside them.

numba looks for a cache folder per source folder in this order
(``numba.core.caching``): ``NUMBA_CACHE_DIR/<folder>_<sha1 of its path>`` when
that variable is set, the folder's own ``__pycache__``, then the same
``<folder>_<sha1>`` name under the user-wide cache (``~/.cache/numba``) for a
read-only install. Every one of those that exists is checked, and the one numba
will write to is created with its marker, so a cache written under any of them
is never trusted after a source change. This module names no package: the
packages name themselves and what lies below them.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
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


def cache_subpath(source_dir: str | os.PathLike) -> str:
    """numba's folder name for the caches of the files in ``source_dir`` under a cache
    root (``_CacheLocator.get_suitable_cache_subpath``: the folder's name and the SHA-1
    of its absolute path)."""
    path = os.path.abspath(source_dir)
    return "_".join([os.path.split(path)[-1], hashlib.sha1(path.encode()).hexdigest()])


def _user_wide_root() -> Path:
    """numba's user-wide cache root (``appdirs.user_cache_dir`` of ``numba``)."""
    try:
        from numba.misc.appdirs import AppDirs

        return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    except ImportError:  # numba absent: nothing caches
        return Path(os.environ.get("XDG_CACHE_HOME", "~/.cache")).expanduser() / "numba"


def _user_cache_dir() -> str:
    """``NUMBA_CACHE_DIR`` as numba read it (``numba.config.CACHE_DIR``), or ''."""
    try:
        from numba.core import config

        return str(config.CACHE_DIR or "")
    except ImportError:
        return os.environ.get("NUMBA_CACHE_DIR", "")


def _writable(path: Path) -> bool:
    """numba's own test (``_CacheLocator.ensure_cache_path``): create it, write a temp file."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def cache_dirs(source_dir: Path) -> tuple[list[Path], Path | None]:
    """Every folder numba may keep ``source_dir``'s caches in, and the one it will use
    now (None if none is writable)."""
    sub = cache_subpath(source_dir)
    user = _user_cache_dir()
    order = ([Path(user) / sub] if user else []) + [source_dir / "__pycache__",
                                                     _user_wide_root() / sub]
    active = next((c for c in order if _writable(c)), None)
    return order, active


def _refresh(cache: Path, digest: str, active: bool) -> None:
    """Drop the ``.nbi`` / ``.nbc`` files in ``cache`` unless its marker holds ``digest``;
    then record it (the folder numba writes to is created for that)."""
    marker = cache / _MARKER
    try:
        if not cache.is_dir() and not active:
            return
        if marker.is_file() and marker.read_text() == digest:
            return
        for f in cache.glob("*.nb[ic]"):
            f.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        marker.write_text(digest)
    except OSError:
        # Not writable: numba cannot write caches there either.
        pass


def register(name: str, init_file: str, depends: tuple[str, ...] = ()) -> None:
    """Register package ``name`` (its ``__init__.py`` is ``init_file``) whose kernels call
    into the already registered packages ``depends``; drop its numba caches, in every
    folder numba may keep them, if any of those sources changed since they were written."""
    folder = Path(os.path.abspath(init_file)).parent
    _FOLDERS[name] = folder
    missing = [d for d in depends if d not in _FOLDERS]
    if missing:
        raise RuntimeError(f"numba_cache.register({name!r}): register {missing} first")
    digest = _digest([_FOLDERS[d] for d in depends] + [folder])
    # numba names a cache folder after each source file's own folder, so every
    # sub-package of ``folder`` has its own.
    for source_dir in sorted({p.parent for p in _sources(folder)}):
        order, active = cache_dirs(source_dir)
        for cache in order:
            _refresh(cache, digest, cache == active)
