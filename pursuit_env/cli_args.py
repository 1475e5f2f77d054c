"""Command-line pieces every ``pursuit`` subcommand shares: the game flags, argparse
with one-line errors, and integer argument types.

Each package registers its own subcommands (``evolution.commands``,
``baselines.cli``) with these, and the ``pursuit`` entry point
(``pursuit.cli``) turns a :class:`UsageError` or ``ValueError`` into one line on
stderr and exit code 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from pursuit_env.config import (
    MAX_CYCLES,
    MAX_GRID_SIDE,
    MAX_ROBOTS,
    MOVE_ORDERS,
    OBSERVATIONS,
    PREY_POLICIES,
    PREY_TIES,
)

#: ``PursuitConfig`` fields with a command-line flag (``--grid-size`` for ``grid_size``).
GAME_FLAGS = ("grid_size", "n_predators", "n_prey", "sensor_range", "prey_sensor_range",
              "max_cycles", "move_order", "observation", "reward_adjacent", "reward_eat",
              "end_on_capture", "prey_policy", "prey_ties")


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


def add_game_args(p: argparse.ArgumentParser) -> None:
    """The game's options as flags (unset flags leave the defaults or a saved game)."""
    g = p.add_argument_group("game (pursuit_env options)")
    g.add_argument("--grid-size", type=int_in(1, MAX_GRID_SIDE), help="side of the torus (default 10)")
    g.add_argument("--n-predators", type=int_in(1, MAX_ROBOTS), help="robots (default 20)")
    g.add_argument("--n-prey", type=int_in(0, MAX_ROBOTS), help="prey (default 1)")
    g.add_argument("--sensor-range", type=int_in(1, MAX_GRID_SIDE),
                   help="predator sensor range (default 2)")
    g.add_argument("--prey-sensor-range", type=int_in(1, MAX_GRID_SIDE),
                   help="prey sensor range (default 2)")
    g.add_argument("--max-cycles", type=int_in(1, MAX_CYCLES),
                   help="steps per episode, the life time (default 20)")
    g.add_argument("--move-order", choices=MOVE_ORDERS, help="predator move order (default random)")
    g.add_argument("--observation", choices=OBSERVATIONS, help="input layout (default paper32)")
    g.add_argument("--reward-adjacent", type=float, help="weight of f1 (default 1)")
    g.add_argument("--reward-eat", type=float, help="weight of f2 (default 1)")
    g.add_argument("--end-on-capture", action="store_true", default=None,
                   help="end the episode at the first capture")
    g.add_argument("--prey-policy", choices=PREY_POLICIES,
                   help="how the prey moves (default paper: flee, fixed tie priority)")
    g.add_argument("--prey-ties", choices=tuple(PREY_TIES),
                   help="deprecated: priority = --prey-policy paper, random = random_ties")


def game_options(args: argparse.Namespace) -> dict:
    """The game options given on the command line (unset ones left out)."""
    opts = {n: getattr(args, n) for n in GAME_FLAGS if getattr(args, n, None) is not None}
    ties = opts.pop("prey_ties", None)
    if ties is not None:
        policy = PREY_TIES[ties]
        if opts.get("prey_policy", policy) != policy:
            raise UsageError(f"--prey-ties {ties} contradicts --prey-policy {opts['prey_policy']}")
        opts["prey_policy"] = policy
    return opts
