"""``pursuit experiment``: placeholder until the experiments module lands."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Register the ``experiment`` subcommand (not yet available)."""
