"""``pursuit evolve`` and ``pursuit show-network``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from evolution import bounds, selection
from evolution.curriculum import CURRICULA, DEFAULT_RECIPE
from evolution.network import ACTIVATIONS, MAPPINGS, TIES, NetworkSpec
from evolution.selection import Operators
from evolution.selection.base import CROSSOVER_POINTS, MUTATION_UNITS
from evolution.trainer import EvolveConfig
from pursuit_env.cli_args import add_game_args, game_options
from pursuit_env.config import MAX_ROBOTS
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

_I = bounds.int_in

# The paper's literal reading (docs/rules.md): cp 0.6, mp 0.03 per bit, lowest-index
# ties, descriptors that name no node ignored, no bias input.
PAPER_PRESET = {"mutation_rate": 0.03, "mutation_unit": "bit", "ties": "lowest",
                "crossover_rate": 0.6, "mapping": "ignore", "bias": False}

# ``--method cmaes`` evaluates every candidate each generation and needs many of
# them (20 settle early on a local optimum; 160 reached the targets on every seed:
# docs/study.md, section 4), so by default it samples 160 and keeps the default's
# episode budget: its generations and the curriculum's stages are scaled by
# 16 / population (a tournament, the unit the default's generations count,
# evaluates 16 genomes).
CMAES_POPULATION = 160
TOURNAMENT_EVALUATIONS = 16


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show defaults, except for options whose default depends on other flags (None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None:
            return action.help or ""
        return super()._get_help_string(action)


def _rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {v}")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``evolve`` and ``show-network``."""
    net, ops = NetworkSpec(), Operators()
    p = sub.add_parser("evolve", help="evolve descriptor networks with the paper's GA",
                       formatter_class=_Help)
    p.add_argument("--method", choices=selection.methods(), default=EvolveConfig.method)
    p.add_argument("--generations", type=_I(0, bounds.MAX_GENERATIONS),
                   help=f"generations in all, curriculum included (one tournament = one "
                        f"generation; default {DEFAULT_RECIPE['generations']}, "
                        f"{EvolveConfig.generations} with --paper)")
    p.add_argument("--curriculum", choices=tuple(CURRICULA),
                   help="stages played before the run's own game (evolution.curriculum; "
                        "default 'encircle', 'none' with --paper; with --method cmaes the "
                        "stages' generations, like the default --generations, are scaled "
                        "by 16 / population to the same episode budget)")
    p.add_argument("--crossover-rate", type=_rate, default=ops.crossover_rate, help="cp")
    p.add_argument("--mutation-rate", type=_rate, default=ops.mutation_rate, help="mp per unit")
    p.add_argument("--mutation-unit", choices=MUTATION_UNITS, default=ops.mutation_unit)
    p.add_argument("--crossover-points", choices=CROSSOVER_POINTS, default=ops.crossover_points)
    p.add_argument("--evaluation", choices=("class", "team"), default=EvolveConfig.evaluation)
    p.add_argument("--episodes-per-generation", type=_I(1, bounds.MAX_EPISODES),
                   help=f"episodes per evaluated genome in the run's own game, selection on "
                        f"their mean (default {DEFAULT_RECIPE['episodes_per_generation']}, "
                        f"{EvolveConfig.episodes_per_generation} with --paper; a curriculum "
                        f"stage may set its own: 'encircle' plays 10)")
    p.add_argument("--different-episodes", action="store_true",
                   help="each genome meets its own episodes (default: a generation shares them)")
    p.add_argument("--population", type=_I(2, bounds.MAX_POPULATION),
                   help=f"genomes per run (default {EvolveConfig.population}; "
                        f"{2 * EvolveConfig.population} with --method islands, "
                        f"{CMAES_POPULATION} with --method cmaes)")
    p.add_argument("--capture-bonus", type=float, default=EvolveConfig.capture_bonus,
                   help="fitness bonus per step with the prey encircled (0: the paper's f1 + f2)")
    p.add_argument("--seed", type=_I(0, bounds.MAX_EVOLVE_SEED), default=0)
    p.add_argument("--descriptors", type=_I(1, 100_000), default=net.n_descriptors, help="n_descriptors")
    p.add_argument("--mapping", choices=tuple(MAPPINGS), default=net.mapping)
    p.add_argument("--activation", choices=tuple(ACTIVATIONS), default=net.activation)
    p.add_argument("--weight-scale", type=float, default=net.weight_scale)
    p.add_argument("--ties", choices=TIES, default=net.ties)
    p.add_argument("--bias", action=argparse.BooleanOptionalAction, default=net.bias,
                   help="constant-1 input node 58")
    p.add_argument("--paper", action="store_true",
                   help="the paper's literal settings: cp 0.6, mp 0.03 per bit, lowest-index "
                        "ties, ignore mapping, no bias, one episode per evaluation, no "
                        "curriculum, one restart, 5000 generations")
    p.add_argument("--checkpoint-every", type=_I(0, bounds.MAX_GENERATIONS),
                   default=EvolveConfig.checkpoint_every)
    p.add_argument("--final-episodes", type=_I(1, bounds.MAX_EPISODES),
                   help=f"held-out episodes per genome to pick the best team (default "
                        f"{DEFAULT_RECIPE['final_episodes']}, {EvolveConfig.final_episodes} "
                        f"with --paper)")
    p.add_argument("--restarts", type=_I(1, bounds.MAX_RESTARTS),
                   help=f"independent runs evolved in lockstep; the best team over them by "
                        f"held-out fitness is the result (default {DEFAULT_RECIPE['restarts']}, "
                        f"{EvolveConfig.restarts} with --paper)")
    p.add_argument("--eval-episodes", type=_I(1, bounds.MAX_EPISODES), default=HELD_OUT_EPISODES,
                   help=f"held-out episodes for the best team's score, from seed "
                        f"{HELD_OUT_SEED} (pursuit eval's defaults)")
    p.add_argument("--snapshot-every", type=_I(0, bounds.MAX_GENERATIONS), default=0,
                   help="keep the best team every so many generations and at the last in "
                        "OUT/snapshots/ (a learning curve's points; 0: none)")
    p.add_argument("--out", type=Path, default=Path("runs/evolve"), help="output folder")
    p.add_argument("--resume", type=Path, metavar="DIR",
                   help="continue the run in DIR with its saved configuration and target "
                        "(--generations extends it, --checkpoint-every may change; any other "
                        "flag must agree with the saved run)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-gif", action="store_true")
    add_game_args(p)
    p.set_defaults(func=cmd_evolve, _parser=p)

    p = sub.add_parser("show-network", help="draw a decoded network to PNG")
    p.add_argument("team", help="run folder or team.npz")
    p.add_argument("--robot", type=_I(0, MAX_ROBOTS - 1), default=0, help="robot whose genome to draw")
    p.add_argument("--out", type=Path, help="PNG path (default: network_<robot>.png beside the team)")
    p.set_defaults(func=cmd_show_network)


#: Flags of the GA's breeding operators, which ``--method cmaes`` (it samples its own
#: candidates) does not use.
OPERATOR_FLAGS = ("crossover_rate", "mutation_rate", "mutation_unit", "crossover_points")


def named_stages(name: str, method: str, population: int) -> tuple[dict, ...]:
    """The stages ``--curriculum name`` gives a run of ``method`` and ``population``
    (``cmaes``: each stage's generations scaled by 16 / population)."""
    stages = CURRICULA[name]
    if method == "cmaes":
        scale = TOURNAMENT_EVALUATIONS / population
        stages = tuple({**st, "generations": max(1, round(st["generations"] * scale))}
                       for st in stages)
    return stages


def check_method_flags(a: argparse.Namespace, given: set[str]) -> None:
    """Flags the chosen method would ignore are an error (one line naming them)."""
    if a.method == "cmaes":
        typed = [f"--{d.replace('_', '-')}" for d in OPERATOR_FLAGS if d in given]
        if typed:
            raise ValueError(f"--method cmaes does not use {', '.join(typed)} (it samples its "
                             "candidates from its own search distribution); drop "
                             f"{'it' if len(typed) == 1 else 'them'}")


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
    final = a.final_episodes if a.final_episodes is not None else (
        EvolveConfig.final_episodes if a.paper else DEFAULT_RECIPE["final_episodes"])
    restarts = a.restarts if a.restarts is not None else (
        EvolveConfig.restarts if a.paper else DEFAULT_RECIPE["restarts"])
    population = a.population if a.population is not None else {
        "islands": 2 * EvolveConfig.population, "cmaes": CMAES_POPULATION}.get(
        a.method, EvolveConfig.population)
    stages = named_stages(a.curriculum or recipe["curriculum"], a.method, population)
    if a.method == "cmaes" and a.generations is None:
        generations = max(1, round(generations * TOURNAMENT_EVALUATIONS / population))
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
        env=game_options(a), capture_bonus=a.capture_bonus, checkpoint_every=a.checkpoint_every,
        final_episodes=final, restarts=restarts,
    )


def cmd_evolve(a: argparse.Namespace) -> int:
    """``pursuit evolve``."""
    from evolution import cli_checks
    from evolution.run import evolve, load_config

    given = cli_checks.given_dests(a._parser, getattr(a, "_argv", []))
    cli_checks.check_paper(a, given, PAPER_PRESET)
    if a.resume is not None:
        if not any((a.resume / f).is_file() for f in ("config.json", "checkpoint.npz")):
            raise ValueError(f"--resume {a.resume}: no config.json there, nothing to resume")
        saved = load_config(a.resume).to_dict()
        cli_checks.check_resume_flags(a, given, saved, PAPER_PRESET)
        config = EvolveConfig.from_dict(cli_checks.resumed_config(a, given, saved))
    else:
        check_method_flags(a, given)
        config = config_from_args(a)
    bounds.check_evolve(config, a.eval_episodes)
    out = a.resume or a.out
    res = evolve(config, out, resume=a.resume is not None, progress=not a.no_progress,
                 eval_episodes=a.eval_episodes, gif=not a.no_gif, snapshot_every=a.snapshot_every,
                 warn=lambda msg: print(f"pursuit evolve: warning: {msg}", file=sys.stderr,
                                        flush=True))
    h = res.summary["held_out"]
    print(f"best team on {h['episodes']} held-out episodes (seed {h.get('seed', HELD_OUT_SEED)}, "
          f"as pursuit eval scores it): team reward {h['team_reward']['mean']:.1f}, "
          f"capture rate {h['captured']['mean']:.0%}")
    print(f"wrote {out}/ (config.json, metrics.csv, team.npz, reward.png"
          f"{'' if a.no_gif else ', best_episode.gif'}{', snapshots/' if a.snapshot_every else ''})")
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
