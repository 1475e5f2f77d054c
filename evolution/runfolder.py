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
- **Claim first**: the folder is created with one atomic ``mkdir`` and locked
  before anything in it is read, written or deleted; the lock file is never
  opened through a symbolic link; a folder another run holds is never touched,
  and a refused run deletes nothing it did not create.
- **Temp files** (``.NAME.XXXXXXXX.tmp`` of interrupted atomic writes of a run's
  own files) are removed once the lock is held and the folder is known to be
  this run's: no writer can be using them then. No other file is removed.
- **Recovery**: a lost or damaged ``config.json`` is rebuilt from the copy in
  ``checkpoint.npz``; a folder is never left that both a fresh start and
  ``--resume`` refuse without saying which files to move.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pursuit_common.signals import RunInterrupted
from pursuit_common.signals import StopSignals as _StopSignals

LOCK_FILE = ".lock"
CONFIG_FILE, CHECKPOINT_FILE = "config.json", "checkpoint.npz"
#: Files that hold a run's results: never overwritten by a restart from 0.
RESULT_FILES = ("metrics.csv", "population.npz", "team.npz", "summary.json")


def resume_command(out: Path) -> str:
    """The shell command that continues the run in ``out``."""
    return f"pursuit evolve --resume {shlex.quote(str(out))}"


#: Every file a run writes into its folder (atomically, through ``NAME``'s temp file).
RUN_FILES = (CONFIG_FILE, CHECKPOINT_FILE, *RESULT_FILES, "reward.png", "best_episode.gif")


def _own_temp(name: str) -> bool:
    """``name`` is the temp file of an atomic write of one of :data:`RUN_FILES`
    (``pursuit_common.atomic``: ``.NAME.<random letters>.tmp``)."""
    return any(re.fullmatch(rf"\.{re.escape(f)}\.[A-Za-z0-9_]+\.tmp", name)
               for f in RUN_FILES)


def clean_temp_files(out: Path) -> list[str]:
    """Remove the debris of this toolkit's interrupted atomic writes of a run's own files
    in ``out`` (never any other file); returns the names removed. Call with the lock held."""
    gone = []
    for p in out.iterdir():
        if _own_temp(p.name) and p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
            gone.append(p.name)
    return gone


def _make_folder(out: Path) -> bool:
    """Create ``out`` if needed; True if this call created it (an atomic ``mkdir``)."""
    if out.is_symlink() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} is a symbolic link to no folder")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} exists and is not a folder")
    created = False
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.mkdir()
        created = True
    except FileExistsError:
        if not out.is_dir():
            raise NotADirectoryError(f"--out {out} exists and is not a folder") from None
    except OSError as exc:
        raise PermissionError(f"--out {out} cannot be created: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise PermissionError(f"--out {out} is not writable")
    return created


def open_lock(out: Path) -> tuple[int, bool]:
    """Open ``out/.lock`` for writing, never through a symbolic link; returns the file
    descriptor and whether this call created the file (``O_EXCL``)."""
    import stat

    path = out / LOCK_FILE
    flags = os.O_RDWR | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    try:
        try:
            fd, made = os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o666), True
        except FileExistsError:
            fd, made = os.open(path, flags), False
    except OSError as exc:
        if path.is_symlink():
            raise ValueError(f"{path} is a symbolic link; refusing to follow it (remove it "
                             "and run again)") from None
        raise PermissionError(f"{path} cannot be opened: {exc.strerror or exc}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ValueError(f"{path} is not a regular file; refusing to use it as the lock")
    return fd, made


def _same_file(fd: int, path: Path) -> bool:
    """The open ``fd`` is still the file at ``path`` (not unlinked or replaced since)."""
    try:
        a, b = os.fstat(fd), os.lstat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


@contextmanager
def locked(out: Path, fresh: bool = False, what: str = "run",
           check: Callable[[Path], None] | None = None) -> Iterator[None]:
    """Hold the exclusive lock on run folder ``out`` (created if needed) for the block.

    The lock is taken before anything in the folder is read, written or
    deleted, and the lock file is never opened through a symbolic link. A
    folder held by another process is left exactly as it is. With ``fresh``
    the folder must then be empty (``check``, default :func:`check_fresh`), before any temp file
    is cleaned; otherwise only this toolkit's own temp files of a run are
    removed. If the block fails in a folder this call created and nothing
    but the lock is in it, the folder is removed again (still under the lock).
    """
    import fcntl

    created = _make_folder(out)
    fd, made_lock = open_lock(out)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if not _same_file(fd, out / LOCK_FILE):  # a refused run removed it meanwhile
                raise OSError
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{out} is in use by another {what} (pid {holder}); wait for it to "
                             "end or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            if fresh:
                (check or check_fresh)(out)
            clean_temp_files(out)
            yield
        except BaseException:
            # A refused run leaves nothing behind: only the lock file (or folder) it made
            # itself, removed while it still holds the lock, so no other run's is touched.
            if made_lock and not (out / CONFIG_FILE).exists() or \
                    created and [p.name for p in out.iterdir()] == [LOCK_FILE]:
                (out / LOCK_FILE).unlink(missing_ok=True)
            if created:
                try:
                    out.rmdir()  # only if empty
                except OSError:
                    pass
            raise
    finally:
        os.close(fd)  # releases the lock


def check_fresh(out: Path) -> None:
    """A fresh run may use ``out``: nothing there but the lock (and a lone ``config.json``,
    and the temp files of a run killed while writing it)."""
    names = sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE and not _own_temp(p.name))
    if names and names != [CONFIG_FILE]:
        raise ValueError(f"--out {out} already holds files ({', '.join(names[:4])}"
                         f"{', ...' if len(names) > 4 else ''}); choose another folder or "
                         f"resume it: {resume_command(out)}")


def config_from_checkpoint(out: Path) -> dict | None:
    """The run configuration stored inside ``out``'s checkpoint, or None if there is none
    (or it is damaged)."""
    from evolution import files

    if not (out / CHECKPOINT_FILE).is_file():
        return None
    try:
        data = files.read_npz(out / CHECKPOINT_FILE)
        return files.checkpoint_config(data, f"checkpoint {out / CHECKPOINT_FILE}").to_dict()
    except ValueError:  # missing or damaged: no recovery from it
        return None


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


class StopSignals(_StopSignals):
    """:class:`pursuit_common.signals.StopSignals` with the run folder's resume message."""

    def interrupted(self, out: Path | None, generation: int) -> RunInterrupted:
        """The exception to raise once the checkpoint at ``generation`` is written."""
        name = signal.Signals(self.requested).name
        where = (f"checkpoint written at generation {generation}; resume with: "
                 f"{resume_command(out)}") if out is not None else "nothing was saved (no --out)"
        return RunInterrupted(f"stopped by {name}: {where}", self.requested)
