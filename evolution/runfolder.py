"""Safe run folders: one writer at a time, results never overwritten, clean interruption.

- **Lock**: a run holds an exclusive ``flock`` on ``OUT/.lock`` while it writes;
  a second run on the same folder fails at once, before writing anything.
- **Fresh start** only in an empty folder (or one holding nothing but a
  ``config.json`` from a run killed before its first checkpoint).
- **Resume** refuses a folder that holds results but no checkpoint (it would
  start again from generation 0 over them) and a finished run (unless the
  target grows).
- **Signals**: SIGINT (Ctrl-C) and SIGTERM finish the current generation,
  write a checkpoint and raise :class:`RunInterrupted`, whose message is the
  command that resumes the run.
- **Temp files** (``.NAME.*.tmp`` of interrupted atomic writes) are removed
  once the lock is held: no writer can be using them then.
- **Recovery**: a lost or damaged ``config.json`` is rebuilt from the copy in
  ``checkpoint.npz``; a folder is never left that both a fresh start and
  ``--resume`` refuse without saying which files to move.
"""

from __future__ import annotations

import os
import shlex
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

LOCK_FILE = ".lock"
CONFIG_FILE, CHECKPOINT_FILE = "config.json", "checkpoint.npz"
#: Files that hold a run's results: never overwritten by a restart from 0.
RESULT_FILES = ("metrics.csv", "population.npz", "team.npz", "summary.json")


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM after writing its checkpoint.

    Attributes:
        message: what happened and the command that resumes the run.
        exit_code: 130 (SIGINT) or 143 (SIGTERM), as a shell reports them.
    """

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.message = message
        self.exit_code = 128 + int(signum)


def resume_command(out: Path) -> str:
    """The shell command that continues the run in ``out``."""
    return f"pursuit evolve --resume {shlex.quote(str(out))}"


def clean_temp_files(out: Path) -> list[str]:
    """Remove debris of interrupted atomic writes in ``out``; returns the names removed."""
    gone = []
    for p in out.iterdir():
        n = p.name
        if p.is_file() and ((n.startswith(".") and n.endswith(".tmp")) or n.endswith(".tmp.gif")
                            or n == ".model.tmp.zip"):
            p.unlink(missing_ok=True)
            gone.append(n)
    return gone


def _make_folder(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PermissionError(f"--out {out} cannot be created: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise PermissionError(f"--out {out} is not writable")


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the exclusive lock on run folder ``out`` (created if needed) for the block."""
    import fcntl

    _make_folder(out)
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{out} is in use by another run (pid {holder}); wait for it to end "
                             "or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        clean_temp_files(out)
        yield
    finally:
        os.close(fd)  # releases the lock


def check_fresh(out: Path) -> None:
    """A fresh run may use ``out``: nothing there but the lock (and a lone ``config.json``)."""
    names = sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE)
    if names and names != [CONFIG_FILE]:
        raise ValueError(f"--out {out} already holds files ({', '.join(names[:4])}"
                         f"{', ...' if len(names) > 4 else ''}); choose another folder or "
                         f"resume it: {resume_command(out)}")


def config_from_checkpoint(out: Path) -> dict | None:
    """The run configuration stored inside ``out``'s checkpoint, or None if there is none."""
    import json

    import numpy as np

    try:
        with np.load(out / CHECKPOINT_FILE, allow_pickle=False) as z:
            saved = json.loads(str(z["config"]))
    except Exception:  # noqa: BLE001 - missing or damaged: no recovery from it
        return None
    return saved if isinstance(saved, dict) else None


def check_resume(out: Path) -> None:
    """``out`` may be resumed: it has a config, and results only together with a checkpoint.

    A lost or damaged ``config.json`` is recovered from the checkpoint, which holds a copy.
    """
    if not (out / CONFIG_FILE).exists() and config_from_checkpoint(out) is None:
        raise ValueError(f"--resume {out}: no {CONFIG_FILE} there, nothing to resume")
    if not (out / CHECKPOINT_FILE).exists():
        found = [f for f in RESULT_FILES if (out / f).exists()]
        if found:
            raise ValueError(f"--resume {out}: {CHECKPOINT_FILE} is missing but {found[0]} is "
                             "there; resuming would restart from generation 0 over those "
                             "results. Restore the checkpoint or start a new --out")


class StopSignals:
    """Turn SIGINT and SIGTERM into a request to stop at the next safe point.

    Use as a context manager around the generation loop and test
    :attr:`requested` (the signal number, or 0) after each generation. A
    second signal of the same kind while one is pending stops at once
    (``KeyboardInterrupt``). Outside the main thread it does nothing.
    """

    def __init__(self) -> None:
        self.requested = 0
        self._old: dict[int, object] = {}

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = signum

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def interrupted(self, out: Path | None, generation: int) -> RunInterrupted:
        """The exception to raise once the checkpoint at ``generation`` is written."""
        name = signal.Signals(self.requested).name
        where = (f"checkpoint written at generation {generation}; resume with: "
                 f"{resume_command(out)}") if out is not None else "nothing was saved (no --out)"
        return RunInterrupted(f"stopped by {name}: {where}", self.requested)
