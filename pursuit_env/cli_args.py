"""The game's options as command-line flags, shared by every ``pursuit`` subcommand that
plays a game. The flags, their help and their ranges are generated from
:class:`~pursuit_env.config.PursuitConfig`'s declarations (:mod:`pursuit_common.options`);
the generic pieces -- one-line errors, integer types -- are in :mod:`pursuit_common.cli_args`.
"""

from __future__ import annotations

import argparse
from typing import Any

from pursuit_common import options
from pursuit_common.cli_args import UsageError
from pursuit_env.config import PREY_TIES, PursuitConfig

#: ``PursuitConfig`` fields with a command-line flag (``--grid-size`` for ``grid_size``).
GAME_FLAGS = tuple(f.dest for f in options.flags(PursuitConfig))


def add_game_args(p: argparse.ArgumentParser) -> None:
    """The game's options as flags (unset flags leave the defaults or a saved game)."""
    options.add_flags(p.add_argument_group("game (pursuit_env options)"), PursuitConfig,
                      append_defaults=False)


def game_options(args: argparse.Namespace) -> dict[str, Any]:
    """The game options given on the command line (unset ones left out); the deprecated
    ``--prey-ties`` is read as the prey policy it means."""
    opts = options.typed_values(PursuitConfig, args)
    ties = opts.pop("prey_ties", None)
    if ties is not None:
        policy = PREY_TIES[ties]
        if opts.get("prey_policy", policy) != policy:
            raise UsageError(f"--prey-ties {ties} contradicts --prey-policy {opts['prey_policy']}")
        opts["prey_policy"] = policy
    return opts
