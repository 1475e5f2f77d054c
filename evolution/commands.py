"""``pursuit evolve``, ``pursuit eval`` and ``pursuit show-network``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from evolution import selection
from evolution.curriculum import CURRICULA, DEFAULT_RECIPE
from evolution.network import ACTIVATIONS, MAPPINGS, TIES, NetworkSpec
from evolution.selection import Operators
from evolution.selection.base import CROSSOVER_POINTS, MUTATION_UNITS
from evolution.trainer import EvolveConfig
from pursuit_env.config import MOVE_ORDERS, OBSERVATIONS, PREY_TIES, PursuitConfig

# The paper's literal reading (RULES.md): cp 0.6, mp 0.03 per bit, lowest-index
# ties, descriptors that name no node ignored, no bias input.
PAPER_PRESET = {"mutation_rate": 0.03, "mutation_unit": "bit", "ties": "lowest",
                "crossover_rate": 0.6, "mapping": "ignore", "bias": False}


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show defaults, except for options whose default depends on other flags (None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None:
            return action.help or ""
        return super()._get_help_string(action)


def _add_env_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("game (pursuit_env options)")
    g.add_argument("--grid-size", type=int, help="side of the torus (default 10)")
    g.add_argument("--n-predators", type=int, help="robots (default 20)")
    g.add_argument("--n-prey", type=int, help="prey (default 1)")
    g.add_argument("--sensor-range", type=int, help="predator sensor range (default 2)")
    g.add_argument("--prey-sensor-range", type=int, help="prey sensor range (default 2)")
    g.add_argument("--max-cycles", type=int, help="steps per episode, the life time (default 20)")
    g.add_argument("--move-order", choices=MOVE_ORDERS, help="predator move order (default random)")
    g.add_argument("--observation", choices=OBSERVATIONS, help="input layout (default paper32)")
    g.add_argument("--reward-adjacent", type=float, help="weight of f1 (default 1)")
    g.add_argument("--reward-eat", type=float, help="weight of f2 (default 1)")
    g.add_argument("--end-on-capture", action="store_true", default=None,
                   help="end the episode at the first capture")
    g.add_argument("--prey-ties", choices=PREY_TIES,
                   help="prey's tie-break: the paper's priority (default) or random")


def env_options(args: argparse.Namespace) -> dict:
    """The game options given on the command line (unset ones left to defaults)."""
    names = ("grid_size", "n_predators", "n_prey", "sensor_range", "prey_sensor_range",
             "max_cycles", "move_order", "observation", "reward_adjacent", "reward_eat",
             "end_on_capture", "prey_ties")
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def _rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {v}")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``evolve``, ``eval`` and ``show-network``."""
    net, ops = NetworkSpec(), Operators()
    p = sub.add_parser("evolve", help="evolve descriptor networks with the paper's GA",
                       formatter_class=_Help)
    p.add_argument("--method", choices=selection.methods(), default=EvolveConfig.method)
    p.add_argument("--generations", type=int,
                   help=f"generations in all, curriculum included (one tournament = one "
                        f"generation; default {DEFAULT_RECIPE['generations']}, "
                        f"{EvolveConfig.generations} with --paper)")
    p.add_argument("--curriculum", choices=tuple(CURRICULA),
                   help="stages played before the run's own game (evolution.curriculum; "
                        "default 'encircle', 'none' with --paper)")
    p.add_argument("--crossover-rate", type=_rate, default=ops.crossover_rate, help="cp")
    p.add_argument("--mutation-rate", type=_rate, default=ops.mutation_rate, help="mp per unit")
    p.add_argument("--mutation-unit", choices=MUTATION_UNITS, default=ops.mutation_unit)
    p.add_argument("--crossover-points", choices=CROSSOVER_POINTS, default=ops.crossover_points)
    p.add_argument("--evaluation", choices=("class", "team"), default=EvolveConfig.evaluation)
    p.add_argument("--episodes-per-generation", type=int,
                   help=f"episodes per evaluated genome in the run's own game, selection on "
                        f"their mean (default {DEFAULT_RECIPE['episodes_per_generation']}, "
                        f"{EvolveConfig.episodes_per_generation} with --paper; a curriculum "
                        f"stage may set its own: 'encircle' plays 10)")
    p.add_argument("--different-episodes", action="store_true",
                   help="each genome meets its own episodes (default: a generation shares them)")
    p.add_argument("--population", type=int,
                   help=f"genomes per run (default {EvolveConfig.population}; "
                        f"{2 * EvolveConfig.population} with --method islands)")
    p.add_argument("--capture-bonus", type=float, default=EvolveConfig.capture_bonus,
                   help="fitness bonus per step with the prey encircled (0: the paper's f1 + f2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--descriptors", type=int, default=net.n_descriptors, help="n_descriptors")
    p.add_argument("--mapping", choices=tuple(MAPPINGS), default=net.mapping)
    p.add_argument("--activation", choices=tuple(ACTIVATIONS), default=net.activation)
    p.add_argument("--weight-scale", type=float, default=net.weight_scale)
    p.add_argument("--ties", choices=TIES, default=net.ties)
    p.add_argument("--bias", action=argparse.BooleanOptionalAction, default=net.bias,
                   help="constant-1 input node 58")
    p.add_argument("--paper", action="store_true",
                   help="the paper's literal settings: cp 0.6, mp 0.03 per bit, lowest-index "
                        "ties, ignore mapping, no bias, one episode per evaluation, no "
                        "curriculum, 5000 generations")
    p.add_argument("--checkpoint-every", type=int, default=EvolveConfig.checkpoint_every)
    p.add_argument("--final-episodes", type=int,
                   help=f"held-out episodes per genome to pick the best team (default "
                        f"{DEFAULT_RECIPE['final_episodes']}, {EvolveConfig.final_episodes} "
                        f"with --paper)")
    p.add_argument("--eval-episodes", type=int, default=200,
                   help="held-out episodes for the best team's summary")
    p.add_argument("--out", type=Path, default=Path("runs/evolve"), help="output folder")
    p.add_argument("--resume", type=Path, metavar="DIR",
                   help="continue the run in DIR (its config.json; --generations may extend it)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-gif", action="store_true")
    _add_env_args(p)
    p.set_defaults(func=cmd_evolve)

    p = sub.add_parser("eval", help="evaluate a team on fresh seeds (mean and 95%% CI)")
    p.add_argument("team", help="run folder / team.npz, SB3 .zip, or random / greedy / distributed")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--json", action="store_true", help="print JSON")
    _add_env_args(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("show-network", help="draw a decoded network to PNG")
    p.add_argument("team", help="run folder or team.npz")
    p.add_argument("--robot", type=int, default=0, help="robot whose genome to draw")
    p.add_argument("--out", type=Path, help="PNG path (default: network_<robot>.png beside the team)")
    p.set_defaults(func=cmd_show_network)


def config_from_args(a: argparse.Namespace) -> EvolveConfig:
    """Build the :class:`EvolveConfig` from ``pursuit evolve`` arguments."""
    cp, mp, unit, ties = a.crossover_rate, a.mutation_rate, a.mutation_unit, a.ties
    mapping, bias = a.mapping, a.bias
    recipe = {"generations": EvolveConfig.generations, "curriculum": "none",
              "episodes_per_generation": EvolveConfig.episodes_per_generation} if a.paper else {
        **DEFAULT_RECIPE, "curriculum": "encircle"}
    generations = a.generations if a.generations is not None else recipe["generations"]
    episodes = (a.episodes_per_generation if a.episodes_per_generation is not None
                else recipe["episodes_per_generation"])
    stages = CURRICULA[a.curriculum or recipe["curriculum"]]
    final = a.final_episodes if a.final_episodes is not None else (
        EvolveConfig.final_episodes if a.paper else DEFAULT_RECIPE["final_episodes"])
    population = a.population if a.population is not None else (
        2 * EvolveConfig.population if a.method == "islands" else EvolveConfig.population)
    if a.paper:
        cp, mp, unit, ties = (PAPER_PRESET["crossover_rate"], PAPER_PRESET["mutation_rate"],
                              PAPER_PRESET["mutation_unit"], PAPER_PRESET["ties"])
        mapping, bias = PAPER_PRESET["mapping"], PAPER_PRESET["bias"]
    return EvolveConfig(
        method=a.method, generations=generations, population=population,
        evaluation=a.evaluation, episodes_per_generation=episodes, stages=stages,
        same_episodes=not a.different_episodes, seed=a.seed,
        operators=Operators(cp, mp, unit, a.crossover_points),
        network=NetworkSpec(a.descriptors, mapping, a.activation, a.weight_scale, ties, bias),
        env=env_options(a), capture_bonus=a.capture_bonus, checkpoint_every=a.checkpoint_every,
        final_episodes=final,
    )


def cmd_evolve(a: argparse.Namespace) -> int:
    """``pursuit evolve``."""
    from evolution.run import evolve

    config = config_from_args(a)
    out = a.resume or a.out
    res = evolve(config, out, resume=a.resume is not None, progress=not a.no_progress,
                 eval_episodes=a.eval_episodes, gif=not a.no_gif)
    h = res.summary["held_out"]
    print(f"best team on {h['episodes']} held-out episodes: team reward "
          f"{h['team_reward']['mean']:.1f}, capture rate {h['captured']['mean']:.0%}")
    print(f"wrote {out}/ (config.json, metrics.csv, team.npz, reward.png"
          f"{'' if a.no_gif else ', best_episode.gif'})")
    return 0


def cmd_eval(a: argparse.Namespace) -> int:
    """``pursuit eval``."""
    from evolution.teams import load_team
    from pursuit_env.evaluate import run_episodes, summarize

    opts = env_options(a)
    policy, env = load_team(a.team, PursuitConfig(**opts) if opts else None, seed=a.seed)
    s = summarize(run_episodes(policy, env, a.episodes, seed=a.seed))
    s["team"] = a.team
    s["seed"] = a.seed
    if a.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"{a.team}: {s['episodes']} episodes, seed {a.seed}")
    for k, label in (("team_reward", "team reward"), ("captured_steps", "captured steps"),
                     ("capture_events", "capture events"), ("captured", "capture rate")):
        m = s[k]
        print(f"  {label:15s} {m['mean']:8.3f}  95% CI [{m['ci_low']:.3f}, {m['ci_high']:.3f}]")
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
