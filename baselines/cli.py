"""``pursuit baseline`` and ``pursuit compare``: placeholder until baselines land."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Register the ``baseline`` and ``compare`` subcommands (not yet available)."""
