"""Command-line pieces every ``pursuit`` subcommand shares: argparse with one-line errors
and integer argument types.

Each package registers its own subcommands (``evolution.commands``,
``baselines.cli``) with these and the game's flags (``pursuit_env.cli_args``), and
the ``pursuit`` entry point (``pursuit.cli``) turns a :class:`UsageError` or
``ValueError`` into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


class UsageError(Exception):
    """A user error: printed as one line, exit code 2, nothing overwritten."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (``pursuit CMD: error: ...``) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def int_in(low: int, high: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``low..high`` (also ``1e6``-style whole numbers)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            try:
                f = float(text)
                v = int(f) if f.is_integer() else None
            except (ValueError, OverflowError):
                v = None
        if v is None or not low <= v <= high:
            raise argparse.ArgumentTypeError(f"expected an integer in {low}..{high}, got {text!r}")
        return v

    parse.__name__ = "integer"
    return parse


def int_at_least(low: int, what: str) -> Callable[[str], int]:
    """An argparse ``type`` accepting integers >= ``low``, with a one-line error."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < low:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    return parse


positive_int = int_at_least(1, "a positive integer")
seed_int = int_at_least(0, "a non-negative integer")
