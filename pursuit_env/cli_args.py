"""The game's options as command-line flags, shared by every ``pursuit`` subcommand that
plays a game (the generic pieces -- one-line errors, integer types -- are in
:mod:`pursuit_common.cli_args`).
"""

from __future__ import annotations

import argparse

from pursuit_common.cli_args import UsageError, int_in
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
