"""Safe run folders: one writer at a time, results never overwritten, clean interruption.

- **Foreign folders**: a folder holding a file a run never writes, or a
  ``config.json`` that is not a GA run's, is refused untouched
  (:mod:`pursuit_common.runfolder`, shared by every trainer and experiment).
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
- **Recovery**: a lost ``config.json``, or one that is not JSON, is rebuilt from the
  copy in ``checkpoint.npz`` (one with unknown or out-of-range values is refused,
  naming the field); a folder is never left that both a fresh start and
  ``--resume`` refuse without saying which files to move.
"""

from __future__ import annotations

import json
import shlex
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pursuit_common import runfolder as _rf
from pursuit_common.runfolder import LOCK_FILE, open_lock  # noqa: F401 - this module's API
from pursuit_common.signals import RunInterrupted
from pursuit_common.signals import StopSignals as _StopSignals

CONFIG_FILE, CHECKPOINT_FILE = "config.json", "checkpoint.npz"
#: Files that hold a run's results: never overwritten by a restart from 0.
RESULT_FILES = ("metrics.csv", "population.npz", "team.npz", "summary.json")


def resume_command(out: Path) -> str:
    """The shell command that continues the run in ``out``."""
    return f"pursuit evolve --resume {shlex.quote(str(out))}"


#: Every file a run writes into its folder (atomically, through ``NAME``'s temp file).
RUN_FILES = (CONFIG_FILE, CHECKPOINT_FILE, *RESULT_FILES, "reward.png", "best_episode.gif")


def is_evolve_folder(out: Path) -> bool:
    """The folder's ``config.json``, if any, is a GA run's (or a checkpoint is there to
    rebuild a damaged one from): not another program's or a user's file of that name."""
    if not (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).is_file():
        return True
    from evolution import files

    try:
        files.read_config(out / CONFIG_FILE)
    except ValueError:
        return False
    return True


#: ``pursuit evolve`` as a :class:`pursuit_common.runfolder.Program`.
PROGRAM = _rf.Program("pursuit evolve", (*RUN_FILES, "snapshots"), mine=is_evolve_folder,
                      first=CONFIG_FILE, restartable=(CONFIG_FILE,))


def _own_temp(name: str) -> bool:
    """``name`` is the temp file of an atomic write of one of :data:`RUN_FILES`."""
    return _rf.own_temp(name, PROGRAM)


def clean_temp_files(out: Path) -> list[str]:
    """Remove the debris of this toolkit's interrupted atomic writes of a run's own files
    in ``out`` (never any other file); returns the names removed. Call with the lock held."""
    return _rf.clean_temp_files(out, PROGRAM)


@contextmanager
def locked(out: Path, fresh: bool = False, what: str = "run",
           check: Callable[[Path], None] | None = None) -> Iterator[None]:
    """Hold the exclusive lock on run folder ``out`` (created if needed) for the block
    (:func:`pursuit_common.runfolder.locked` for ``pursuit evolve``): a folder holding
    another program's or a user's files is refused untouched; with ``fresh`` the
    folder must then pass ``check`` (default :func:`check_fresh`)."""
    program = PROGRAM if what == PROGRAM.what else _rf.Program(
        PROGRAM.name, PROGRAM.files, PROGRAM.mine, PROGRAM.first, PROGRAM.restartable,
        what=what)
    with _rf.locked(out, program, fresh, check or check_fresh):
        yield


@contextmanager
def claimed(out: Path | None, resume: bool) -> Iterator[None]:
    """Run folder ``out`` held (:func:`locked`) and checked for a fresh or a resumed run
    (:func:`prepare_output`) for the block; ``None``: no folder, nothing to claim."""
    if out is None:
        yield
        return
    if resume and not out.is_dir():
        raise ValueError(f"--resume {out}: no such folder")
    # Checked under the lock before any temp file is cleaned: a refused run, fresh or
    # resumed, leaves the folder as it found it.
    with _rf.locked(out, PROGRAM, True, lambda o: prepare_output(o, resume)):
        yield


def check_fresh(out: Path) -> None:
    """A fresh run may use ``out``: nothing there but the lock (and a lone ``config.json``,
    and the temp files of a run killed while writing it)."""
    hint = f"choose another folder or resume it: {resume_command(out)}"
    _rf.check_fresh(out, _rf.Program(PROGRAM.name, PROGRAM.files,
                                     restartable=PROGRAM.restartable, resume_hint=hint))


def check_resume(out: Path) -> None:
    """``out`` may be resumed: it has a config (or a checkpoint holding a copy of it), and
    results only together with a checkpoint."""
    if not (out / CONFIG_FILE).exists() and not (out / CHECKPOINT_FILE).is_file():
        raise ValueError(f"--resume {out}: no {CONFIG_FILE} there, nothing to resume")
    if not (out / CHECKPOINT_FILE).exists():
        found = [f for f in RESULT_FILES if (out / f).exists()]
        if found:
            raise ValueError(f"--resume {out}: {CHECKPOINT_FILE} is missing but {found[0]} is "
                             "there; resuming would restart from generation 0 over those "
                             "results. Restore the checkpoint or start a new --out")


def prepare_output(out: Path, resume: bool) -> None:
    """Check that ``out`` may be used by a fresh or a resumed run (the caller holds its
    lock); never overwrite a run unasked."""
    if resume:
        check_resume(out)
    else:
        finished = finished_generations(out)
        if finished is not None:
            # check_fresh would suggest a bare --resume, which refuses a finished run.
            raise ValueError(f"--out {out} holds a finished run ({finished} generations); "
                             f"{extend_hint(out, finished)}")
        if not (out / CHECKPOINT_FILE).exists():
            found = [f for f in RESULT_FILES if (out / f).exists()]
            if found:  # --resume refuses these too (no checkpoint to continue from)
                raise ValueError(f"--out {out} already holds results ({found[0]}) without a "
                                 f"{CHECKPOINT_FILE} to continue from; give another --out")
        check_fresh(out)


def finished_generations(out: Path) -> int | None:
    """The generations of the finished, resumable run in ``out`` (summary.json and a
    checkpoint beside it), or None."""
    if not ((out / "summary.json").is_file() and (out / CHECKPOINT_FILE).is_file()):
        return None
    try:
        g = json.loads((out / "summary.json").read_text()).get("generations")
    except (OSError, ValueError, AttributeError):
        return None
    return g if isinstance(g, int) and not isinstance(g, bool) and g >= 0 else None


def extend_hint(out: Path, generations: int) -> str:
    """What works on a finished run: extend it past ``generations``, or a new folder."""
    return (f"extend it with: {resume_command(out)} --generations "
            f"{max(2 * generations, generations + 1)} (any number above {generations}), "
            f"or give another --out for a new run")


class StopSignals(_StopSignals):
    """:class:`pursuit_common.signals.StopSignals` with the resume message of run folder
    ``out`` (``None``: a run that saves nothing)."""

    def __init__(self, out: Path | None = None) -> None:
        super().__init__()
        self.out = out

    def interrupted(self, generation: int) -> RunInterrupted:
        """The exception to raise once the checkpoint at ``generation`` is written."""
        name = signal.Signals(self.requested).name
        out = self.out
        where = (f"checkpoint written at generation {generation}; resume with: "
                 f"{resume_command(out)}") if out is not None else "nothing was saved (no --out)"
        return RunInterrupted(f"stopped by {name}: {where}", self.requested)
