"""``pursuit evolve``, ``pursuit eval``, ``pursuit show-network`` (placeholder)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Register the evolution subcommands."""
