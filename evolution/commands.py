"""``pursuit evolve`` and ``pursuit show-network``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from evolution import bounds, selection
from evolution.cli_checks import config_from_args, evolve_config, named_stages
from evolution.config import EvolveConfig
from evolution.curriculum import CURRICULA
from pursuit_common import options
from pursuit_env.cli_args import add_game_args
from pursuit_env.config import MAX_ROBOTS
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

_I = bounds.int_in

#: What ``--paper`` fixes (flag dest -> value), read from the options' ``paper=``.
PAPER_PRESET = options.preset(EvolveConfig, "paper")
#: Importable from here as before (the argv -> config step is ``evolution.cli_checks``).
__all__ = ["PAPER_PRESET", "cmd_evolve", "cmd_show_network", "config_from_args", "named_stages",
           "register"]


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show defaults, except for options whose default depends on other flags (None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None:
            return action.help or ""
        return super()._get_help_string(action)


def _shown_defaults(method: type, config: type) -> dict:
    """The defaults ``pursuit evolve --method M`` runs, as its help names them: the
    method's own, with the generations it scales to its episode budget."""
    shown = method.command_defaults()
    generations = shown.get("generations", options.preset(config, "recipe")["generations"])
    population = shown.get("population", config.population)
    return {**shown, "generations": method.default_generations(generations, population)}


def register(sub: argparse._SubParsersAction, config: type = EvolveConfig) -> None:
    """Register ``evolve`` and ``show-network``.

    ``evolve``'s configuration flags are generated from ``config``'s options
    (:mod:`pursuit_common.options`); the flags below are those of the command itself.
    """
    p = sub.add_parser("evolve", help="evolve descriptor networks with the paper's GA",
                       formatter_class=_Help)
    options.add_flags(p, config, {m: _shown_defaults(cls, config) for m, cls in selection.registry.items()})
    recipe = options.preset(config, "recipe").get("stages", "none")
    p.add_argument("--curriculum", choices=tuple(CURRICULA),
                   help=f"stages played before the run's own game (evolution.curriculum; "
                        f"default {recipe!r}, 'none' with --paper; with --method cmaes the "
                        "stages' generations, like the default --generations, are scaled "
                        "by 16 / population to the same episode budget)")
    p.add_argument("--paper", action="store_true",
                   help=f"the paper's literal settings: {options.preset_help(config)}")
    p.add_argument("--eval-episodes", type=_I(1, bounds.MAX_EPISODES), default=HELD_OUT_EPISODES,
                   help=f"held-out episodes for the best team's score, from seed "
                        f"{HELD_OUT_SEED} (pursuit eval's defaults)")
    p.add_argument("--snapshot-every", type=_I(0, bounds.MAX_GENERATIONS), default=0,
                   help="keep the best team every so many generations and at the last in "
                        "OUT/snapshots/ (a learning curve's points; 0: none)")
    p.add_argument("--out", type=Path, default=Path("runs/evolve"), help="output folder")
    free = [f.flag for f in options.flags(config)
            if f.option.resume == "free" and f.dest != "generations"]
    p.add_argument("--resume", type=Path, metavar="DIR",
                   help=f"continue the run in DIR with its saved configuration and target "
                        f"(--generations extends it, {', '.join(free)} may change; any other "
                        "flag must agree with the saved run)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-gif", action="store_true")
    add_game_args(p)
    p.set_defaults(func=cmd_evolve, _parser=p, _config=config)

    p = sub.add_parser("show-network", help="draw a decoded network to PNG")
    p.add_argument("team", help="run folder or team.npz")
    p.add_argument("--robot", type=_I(0, MAX_ROBOTS - 1), default=0, help="robot whose genome to draw")
    p.add_argument("--out", type=Path, help="PNG path (default: network_<robot>.png beside the team)")
    p.set_defaults(func=cmd_show_network)


def cmd_evolve(a: argparse.Namespace) -> int:
    """``pursuit evolve``."""
    from evolution.run import evolve

    config = evolve_config(a)
    out = a.resume or a.out
    res = evolve(config, out, resume=a.resume is not None, progress=not a.no_progress,
                 eval_episodes=a.eval_episodes, gif=not a.no_gif, snapshot_every=a.snapshot_every,
                 warn=lambda msg: print(f"pursuit evolve: warning: {msg}", file=sys.stderr,
                                        flush=True))
    h = res.summary["held_out"]
    print(f"best team on {h['episodes']} held-out episodes (seed {h.get('seed', HELD_OUT_SEED)}, "
          f"as pursuit eval scores it): team reward {h['team_reward']['mean']:.1f}, "
          f"capture rate {h['captured']['mean']:.0%}")
    from evolution.runfolder import RUN_FILES

    written = [f for f in RUN_FILES if (Path(out) / f).is_file()]
    print(f"wrote {out}/ ({', '.join(written)}{', snapshots/' if a.snapshot_every else ''})")
    return 0


def cmd_show_network(a: argparse.Namespace) -> int:
    """``pursuit show-network``."""
    from evolution.artifacts import draw_network
    from evolution.teams import EvolvedTeam

    team = EvolvedTeam.load(a.team)
    n = team.genomes.shape[0]
    if not 0 <= a.robot < team.env.n_predators:
        raise ValueError(f"--robot must be in 0..{team.env.n_predators - 1}, got {a.robot}")
    genome = team.genomes[a.robot if n > 1 else 0]
    base = Path(a.team) if Path(a.team).is_dir() else Path(a.team).parent
    out = a.out or base / f"network_{a.robot}.png"
    edges = draw_network(genome, team.spec, team.env, out,
                         title=f"robot {a.robot}: {int(np.count_nonzero(genome))} set bits")
    print(f"wrote {out} ({edges} edges)")
    return 0
