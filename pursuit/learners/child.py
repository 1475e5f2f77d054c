"""The training process of one comparison task: ``python -m pursuit.learners.child pursuit
ARGS...`` (the ``pursuit`` command) or ``... script PATH ARGS...`` (a Python script).

It ends with the task process that started it (``PURSUIT_DIE_WITH_PARENT=1``). Its thread
counts come from the task: ``NUMBA_NUM_THREADS`` and ``OMP_NUM_THREADS`` in its environment
(numba reads them once, at its import) and ``torch.set_num_threads(PURSUIT_TORCH_THREADS)``
before a torch learner starts, so every learner runs on the same threads whatever the
machine's defaults.
"""

from __future__ import annotations

import os
import sys


def _torch_threads() -> None:
    n = os.environ.get("PURSUIT_TORCH_THREADS")
    if not n:
        return
    try:  # only where torch is installed: the GA never needs it
        import torch
    except ImportError:
        return
    torch.set_num_threads(int(n))


def main(argv: list[str] | None = None) -> int:
    """Run the training command ``argv``; returns its exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 1 or argv[0] not in ("pursuit", "script") or (argv[0] == "script" and len(argv) < 2):
        print("usage: python -m pursuit.learners.child {pursuit ARGS | script PATH ARGS}",
              file=sys.stderr)
        return 2
    if os.environ.get("PURSUIT_DIE_WITH_PARENT") == "1":
        # A sweep killed with SIGKILL leaves no trainer writing into its run folder; the
        # next start resumes the run from its last checkpoint instead.
        from evolution.experiments.executors import die_with_parent

        die_with_parent(os.getppid())
    if argv[0] == "script" or argv[1:3] == ["baseline", "train"]:
        _torch_threads()
    if argv[0] == "pursuit":
        from pursuit.cli import main as pursuit_main

        return pursuit_main(argv[1:])
    import runpy

    sys.argv = argv[1:]
    try:
        runpy.run_path(argv[1], run_name="__main__")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
