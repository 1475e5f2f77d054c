"""Safe output folders for every program that writes one (trainers, experiments).

A program describes itself once (:class:`Program`: its name, the files it
writes, how to recognise a folder it wrote) and claims its ``--out`` with
:func:`locked`:

- **Foreign folders are left alone**: a folder holding a file the program never
  writes, or files of its names that another program (or a user) wrote, is
  refused before anything in it is touched: no lock file, no temp-file cleanup,
  no write. The check is repeated once the lock is held.
- **Lock**: the program holds an exclusive ``flock`` on ``OUT/.lock`` while it
  writes; a second one on the same folder fails at once. The lock file is never
  opened through a symbolic link.
- **Claim first**: the folder is created with one atomic ``mkdir`` and locked
  before anything in it is written or deleted; a refused run deletes nothing it
  did not create.
- **Fresh** (:func:`check_fresh`) only in an empty folder, or one holding the
  program's own leftovers that a restart may replace (``Program.restartable``).
- **Temp files** (``.NAME.XXXXXXXX.tmp`` of interrupted atomic writes of the
  program's own files, :mod:`pursuit_common.atomic`) are removed once the lock is
  held and the folder is known to be the program's. No other file is removed.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

LOCK_FILE = ".lock"

#: Files that name the program that wrote a folder (for the refusal's message only).
_SIGNATURES = (
    ("sweep.json", "an experiment sweep (pursuit experiment)"),
    ("checkpoint.npz", "a pursuit evolve run"),
    ("population.npz", "a pursuit evolve run"),
    ("checkpoint.pt", "a MARL training run (pursuit baseline train mappo|ippo|qmix)"),
    ("model.npz", "a MARL model (pursuit baseline train mappo|ippo|qmix)"),
    ("model.zip", "an SB3 model (pursuit baseline train ppo|dqn)"),
)


@dataclass(frozen=True)
class Program:
    """What one program writes into its output folder.

    Attributes:
        name: the command, for messages (``pursuit baseline train mappo``).
        files: every name it writes directly in the folder (files and folders);
            ``None``: any name, once :attr:`mine` recognises the folder (a sweep's
            analysis outputs vary with the experiment).
        mine: whether the files of those names in a folder are this program's
            (reads the folder's identifying files; a folder holding none of
            them passes).
        first: the first file the program writes; a refused run keeps a lock
            file it created only once that file exists (an earlier run's lock).
        restartable: names a fresh start may replace without ``--force`` (the
            lone ``config.json`` of a run killed before its first checkpoint).
        temps: further temp names of its own (not :mod:`~pursuit_common.atomic`'s).
        what: the word for one of its runs in messages (``run``, ``sweep``).
        resume_hint: what to do with a folder of its own that a fresh start refuses.
    """

    name: str
    files: tuple[str, ...] | None
    mine: Callable[[Path], bool] = lambda out: True
    first: str = "config.json"
    restartable: tuple[str, ...] = ()
    temps: tuple[str, ...] = ()
    what: str = "run"
    resume_hint: str = "choose another folder"


def own_temp(name: str, program: Program) -> bool:
    """``name`` is the temp file of an atomic write of one of ``program``'s files
    (``pursuit_common.atomic``: ``.NAME.<random letters>.tmp``), or one of its own temps."""
    if name in program.temps:
        return True
    m = re.fullmatch(r"\.(.+)\.[A-Za-z0-9_]+\.tmp", name)
    return bool(m) and (program.files is None or m.group(1) in program.files)


def _names(out: Path, program: Program) -> list[str]:
    """The folder's entries, less the lock and the program's own temp files."""
    return sorted(p.name for p in out.iterdir()
                  if p.name != LOCK_FILE and not own_temp(p.name, program))


def owner_of(names: list[str]) -> str | None:
    """The toolkit program whose layout ``names`` shows, in words (None: none known)."""
    return next((who for f, who in _SIGNATURES if f in names), None)


def _listing(names: list[str]) -> str:
    return ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")


def check_foreign(out: Path, program: Program) -> None:
    """Refuse ``out`` if it holds anything ``program`` did not write (read only)."""
    if not out.is_dir():
        return
    names = _names(out, program)
    if not names:
        return
    others = [] if program.files is None else [n for n in names if n not in program.files]
    if not others:
        if program.mine(out):
            return
        others = names
    who = owner_of(names)
    head = f"already holds {who}" if who else "already holds files"
    raise ValueError(f"--out {out} {head} ({_listing(others)}) that {program.name} did not "
                     f"write; it never writes into such a folder: choose another --out")


def clean_temp_files(out: Path, program: Program) -> list[str]:
    """Remove the debris of ``program``'s interrupted atomic writes in ``out`` (never any
    other file); returns the names removed. Call with the lock held."""
    gone = []
    for p in out.iterdir():
        if own_temp(p.name, program) and p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
            gone.append(p.name)
    return gone


def check_fresh(out: Path, program: Program) -> None:
    """A fresh run of ``program`` may use ``out``: nothing there but the lock, its own temp
    files and the names in ``program.restartable``."""
    names = [n for n in _names(out, program) if n not in program.restartable]
    if names:
        raise ValueError(f"--out {out} already holds files ({_listing(names)}); "
                         f"{program.resume_hint}")


def make_folder(out: Path) -> bool:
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
def locked(out: Path, program: Program, fresh: bool = False,
           check: Callable[[Path], None] | None = None) -> Iterator[None]:
    """Hold the exclusive lock on ``program``'s folder ``out`` (created if needed) for the block.

    A folder holding what ``program`` did not write is refused before anything in
    it is touched (:func:`check_foreign`). Then the lock is taken before anything
    in the folder is written or deleted; a folder held by another process is left
    exactly as it is. With ``fresh`` the folder must then pass ``check`` (default
    :func:`check_fresh`) before any temp file is cleaned. If the block fails in a
    folder this call created and nothing but the lock is in it, the folder is
    removed again (still under the lock).
    """
    import fcntl

    check_foreign(out, program)
    created = make_folder(out)
    fd, made_lock = open_lock(out)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if not _same_file(fd, out / LOCK_FILE):  # a refused run removed it meanwhile
                raise OSError
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{out} is in use by another {program.what} (pid {holder}); wait "
                             "for it to end or choose another --out") from None
        try:
            # Again under the lock: the folder may have changed since the first look.
            check_foreign(out, program)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            if fresh:
                (check or (lambda o: check_fresh(o, program)))(out)
            clean_temp_files(out, program)
            yield
        except BaseException:
            # A refused run leaves nothing behind: only the lock file (or folder) it made
            # itself, removed while it still holds the lock, so no other run's is touched.
            if made_lock and not (out / program.first).exists() or \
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
