"""Helpers shared by the test files (imported by name: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import signal

from pursuit.cli import main


def run(capsys, argv: list[str]) -> tuple[int, str]:
    """``pursuit ARGV`` in-process: its exit code and its stderr, stripped."""
    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    return int(rc), capsys.readouterr().err.strip()


def interrupt_at(monkeypatch, n: int):
    """SIGINT during the MARL trainer's n-th held-out evaluation (with ``eval_every=1``,
    the n-th iteration's end); returns a function that undoes the patch."""
    from baselines import marl

    real = marl.evaluate_team
    calls = []

    def interrupting(*args, **kwargs):
        calls.append(1)
        res = real(*args, **kwargs)
        if len(calls) == n:
            signal.raise_signal(signal.SIGINT)
        return res

    monkeypatch.setattr(marl, "evaluate_team", interrupting)
    return lambda: monkeypatch.setattr(marl, "evaluate_team", real)
