"""Atomic file writes: a temporary file in the same folder, then ``os.replace``.

A reader, or a run killed at any moment, sees the old file or the new one,
never a half-written one. Every artifact of the toolkit goes through here.
The new file gets the mode an ordinary ``open`` would give it (``0o666`` less the
umask), and the folder is fsynced after the rename so the new name survives a
power loss.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def fsync_dir(path: str | os.PathLike) -> None:
    """fsync a folder, so that a rename inside it is durable (a no-op where unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


#: ``NAME:K`` in this variable kills the process (SIGKILL) at the K-th atomic write of a
#: file called NAME, once the temp file is written and before the rename: the worst
#: moment for a kill, reproduced exactly by the tests of recovery. ``NAME:K:SIGINT``
#: (any signal name) sends that signal instead, at the same point.
KILL_VARIABLE = "PURSUIT_TEST_KILL_AT"
_writes: dict[str, int] = {}


def _kill_point(name: str) -> None:
    """Signal this process here if :data:`KILL_VARIABLE` names this write."""
    spec = os.environ.get(KILL_VARIABLE)
    if not spec:
        return
    target, k, sig = ([*spec.split(":"), "SIGKILL"])[:3]
    if target != name:
        return
    _writes[name] = _writes.get(name, 0) + 1
    if k.isdigit() and _writes[name] == int(k):
        import signal

        os.kill(os.getpid(), getattr(signal, sig, signal.SIGKILL))


def atomic_write(path: str | os.PathLike, mode: str, write: Callable[[IO], Any]) -> None:
    """Call ``write(file)`` on a temporary file opened with ``mode``, then rename it to ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 -> what open() would give
        with os.fdopen(fd, mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        _kill_point(path.name)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text atomically."""
    atomic_write(path, "w", lambda f: f.write(text))


def atomic_savez(path: str | os.PathLike, **arrays: Any) -> None:
    """``np.savez`` to ``path`` atomically."""
    import numpy as np

    atomic_write(path, "wb", lambda f: np.savez(f, **arrays))


def atomic_savefig(fig: Any, path: str | os.PathLike, **kwargs: Any) -> None:
    """``fig.savefig`` to ``path`` atomically (the format from the path's suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    atomic_write(path, "wb", lambda f: fig.savefig(f, format=fmt, **kwargs))


def atomic_write_csv(path: str | os.PathLike, rows: list[dict[str, Any]]) -> None:
    """Rows of dicts as CSV, atomically: the union of their keys as columns (first
    seen first), ``None`` as an empty cell."""
    import csv

    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]

    def write(f: IO) -> None:
        w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})

    atomic_write(path, "w", write)
