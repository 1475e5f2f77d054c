"""SIGINT and SIGTERM as a request to stop at the next safe point (every long-running trainer).

A trainer wraps its loop in :class:`StopSignals`, tests :attr:`StopSignals.requested`
after each unit of work (a generation, an iteration), writes its checkpoint and
raises :class:`RunInterrupted`, whose ``exit_code`` is what a shell reports for the
signal (130, 143).
"""

from __future__ import annotations

import signal
import threading
from types import FrameType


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


class StopSignals:
    """Turn SIGINT and SIGTERM into a request to stop at the next safe point.

    Use as a context manager around the loop and test :attr:`requested` (the
    signal number, or 0) after each unit of work. A second signal of the same
    kind while one is pending stops at once (``KeyboardInterrupt``). Outside the
    main thread it does nothing.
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
