"""The ``pursuit`` command line: one entry point, one subcommand per job.

Each subcommand lives in the module that owns its job and registers itself
through a ``register(subparsers)`` function; this file only wires them up and
turns user errors into a one-line message with exit code 2.
"""

from __future__ import annotations

import argparse
import sys


class UsageError(Exception):
    """A user error: printed as one line, exit code 2, nothing overwritten."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``pursuit CMD: error: ...``) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``pursuit`` parser with every subcommand registered."""
    from baselines import cli as baselines_cli
    from evolution import commands
    from evolution.experiments import cli as experiments_cli

    parser = _Parser(
        prog="pursuit", description="Multi-robot pursuit: evolve, evaluate, compare."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands.register(sub)
    experiments_cli.register(sub)
    baselines_cli.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 user error)."""
    from evolution.runfolder import RunInterrupted

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args._argv = argv  # which flags were typed (``evolution.cli_checks``)
    try:
        return int(args.func(args) or 0)
    except (UsageError, ValueError, OSError, OverflowError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__  # always one line
        print(f"pursuit {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"pursuit {args.command}: error: out of memory; use smaller sizes", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        print(f"pursuit {args.command}: {exc.message}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"pursuit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
