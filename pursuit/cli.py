"""The ``pursuit`` command line: one entry point, one subcommand per job.

Each package registers its own subcommands through a ``register(subparsers)``
function (``evolution.commands``: ``evolve``, ``show-network``;
``evolution.experiments.cli``: ``experiment``; ``baselines.cli``: ``baseline
train``; ``pursuit.learners.cli``: ``experiment learners``); this module adds
the two that take any kind of team (``eval``, ``compare``, through
:mod:`pursuit.teams`) and turns user errors into one line on stderr with exit
code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pursuit_common.cli_args import OneLineParser, UsageError, int_in
from pursuit_env.cli_args import add_game_args, game_options

MAX_EPISODES = 10_000_000  # episodes of one evaluation
MAX_EVAL_SEED = 2**63 - 1  # seeds are 63-bit
TRUST_HELP = ("load an SB3 .zip that has no model.json sidecar with Stable-Baselines3's own "
              "loader, which runs code pickled in the file: only for files you made yourself "
              "(docs/baselines.md)")


def build_parser() -> argparse.ArgumentParser:
    """The ``pursuit`` parser with every subcommand registered."""
    from baselines import cli as baselines_cli
    from evolution import commands
    from evolution.experiments import cli as experiments_cli

    parser = OneLineParser(
        prog="pursuit", description="Multi-robot pursuit: evolve, evaluate, compare."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    commands.register(sub)
    _register_eval(sub)
    experiments_cli.register(sub, extra={"learners": LEARNERS_HELP})
    baselines_cli.register(sub)
    _register_compare(sub)
    return parser


LEARNERS_HELP = ("every learner x its training seeds as one resumable sweep, scored on the "
                 "held-out episodes, aggregated with rliable")


def _register_eval(sub: argparse._SubParsersAction) -> None:
    from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

    p = sub.add_parser(
        "eval", help="evaluate a team on held-out episodes (mean and 95%% CI)",
        description=f"Play a team on held-out episodes and print the mean and 95% CI of each "
                    f"metric. The defaults ({HELD_OUT_EPISODES} episodes, seed {HELD_OUT_SEED}) "
                    f"are the protocol of the score pursuit evolve prints at its end and of the "
                    f"README's tables. A saved model or run plays its own game (its model.json "
                    f"or config.json); game flags change it.")
    p.add_argument("team", help="run folder / team.npz, SB3 .zip, or random / greedy / distributed")
    p.add_argument("--episodes", type=int_in(1, MAX_EPISODES), default=HELD_OUT_EPISODES,
                   help=f"episodes to play (default {HELD_OUT_EPISODES})")
    p.add_argument("--seed", type=int_in(0, MAX_EVAL_SEED), default=HELD_OUT_SEED,
                   help=f"seed of the episodes' placements and of the team's own random "
                        f"choices (default {HELD_OUT_SEED})")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--ring", action="store_true",
                   help="also count what the robots of held rings do (EAT, push against the "
                        "prey, another blocked move) and the EAT reward the non-eating ones "
                        "give up (pursuit_env.ring)")
    p.add_argument("--trust-model", action="store_true", help=TRUST_HELP)
    add_game_args(p)
    p.set_defaults(func=cmd_eval)


def cmd_eval(a: argparse.Namespace) -> int:
    """``pursuit eval``."""
    from pursuit.teams import load_team
    from pursuit_env.evaluate import run_episodes, summarize
    from pursuit_env.ring import RingCounter, ring_summary

    # The game flags change the team's own game (a saved model's or run's), not the default.
    policy, env = load_team(a.team, None, seed=a.seed, trust_model=a.trust_model,
                            options=game_options(a))
    ring = RingCounter(env) if a.ring else None
    s = summarize(run_episodes(policy, env, a.episodes, seed=a.seed, on_step=ring), env)
    s["team"] = a.team
    s["seed"] = a.seed
    if ring is not None:
        s["ring"] = ring_summary(ring, env, a.episodes)
    if a.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"{a.team}: {s['episodes']} episodes, seed {a.seed}")
    for k, label in (("team_reward", "team reward"), ("captured_steps", "captured steps"),
                     ("capture_events", "capture events"), ("captured", "capture rate")):
        m = s[k]
        print(f"  {label:15s} {m['mean']:8.3f}  95% CI [{m['ci_low']:.3f}, {m['ci_high']:.3f}]")
    if ring is not None:
        r = s["ring"]
        print(f"  held rings: {r['ring_robot_steps']:,} ring robot-steps; EAT {r['eat']:.1%}, "
              f"push {r['push']:.1%}, other blocked move {r['other']:.1%}; "
              f"{r['pushers_per_ring']:.2f} non-eating robots a ring; "
              f"EAT reward given up {r['eat_reward_lost']:.2f} an episode")
    return 0


def _register_compare(sub: argparse._SubParsersAction) -> None:
    from baselines.cli import add_config_arg
    from baselines.compare import EVAL_SEED

    cp = sub.add_parser(
        "compare", help="compare teams on the same held-out seeds (table + plot)",
        description="Evaluate teams on the same episodes; writes OUT/compare.md, compare.csv "
                    "and compare.png. Team specs: a scripted name (random, greedy, distributed, "
                    "distributed:nearest ...), a saved SB3 model (.zip or its directory), an RLlib "
                    "PPO folder (examples/rllib_ppo.py; with --trust-model), or an evolved run "
                    "folder / team.npz; prefix LABEL= to name a row. Every team plays one "
                    "world (the game flags or --config); a saved model reads its own inputs "
                    "there unless --observation / --sensor-range is given.")
    cp.add_argument("--teams", default="random,greedy,distributed",
                    help="comma-separated team specs (default: random,greedy,distributed)")
    cp.add_argument("--episodes", type=int_in(1, MAX_EPISODES), default=1000)
    cp.add_argument("--seed", type=int_in(0, MAX_EVAL_SEED), default=EVAL_SEED,
                    help=f"evaluation seed (default {EVAL_SEED}, held out from training)")
    cp.add_argument("--team-seed", type=int_in(0, MAX_EVAL_SEED), default=None,
                    help="seed of the teams' own random choices (default: the evaluation "
                         "seed, as pursuit eval plays them)")
    cp.add_argument("--out", default="results/compare", help="output directory")
    cp.add_argument("--batch", type=int_in(1, 100_000), default=256, help="worlds per batch")
    cp.add_argument("--force", action="store_true", help="overwrite an existing comparison")
    cp.add_argument("--trust-model", action="store_true", help=TRUST_HELP)
    add_config_arg(cp)
    add_game_args(cp)
    cp.set_defaults(func=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    """``pursuit compare``."""
    from baselines import compare as cmp
    from baselines.cli import game_config
    from pursuit.teams import INPUT_OPTIONS, resolve_games

    cfg = game_config(args)
    # Input flags typed apply to every team (a model that reads others is refused, naming the
    # flags that fit); untyped, each saved model reads its own inputs on the same world.
    typed = set(game_options(args)) & set(INPUT_OPTIONS)
    out = Path(args.out)
    existing = [out / f for f in ("compare.md", "compare.csv", "compare.png") if (out / f).exists()]
    if existing and not args.force:
        raise UsageError(f"{existing[0]} exists; pass --force to overwrite the comparison")
    specs = [s for s in (t.strip() for t in args.teams.split(",")) if s]
    if not specs:
        raise UsageError("--teams is empty")
    team_seed = args.seed if args.team_seed is None else args.team_seed
    teams, costs, games = resolve_games(specs, cfg, seed=team_seed, trust_model=args.trust_model,
                                        own_inputs=not typed)
    for label, team in teams.items():
        meta = getattr(team, "meta", None)
        if isinstance(meta, dict) and meta.get("seed") == args.seed:
            print(f"pursuit compare: warning: {label} was trained with seed {args.seed}, the "
                  "evaluation seed; its episodes are not held out", file=sys.stderr)
        if isinstance(meta, dict) and "config" in meta and _game_of(meta["config"]) != games[label]:
            print(f"pursuit compare: warning: {label} was trained on another game config "
                  f"({meta['config']})", file=sys.stderr)
    rows = cmp.compare(teams, cfg, args.episodes, args.seed, out, costs, batch=args.batch,
                       games=games)
    print((out / "compare.md").read_text(), end="")
    print(f"wrote {out / 'compare.md'}, {out / 'compare.csv'}, {out / 'compare.png'} "
          f"({len(rows)} teams)")
    return 0


def _game_of(saved: object) -> object:
    """A saved game config as a ``PursuitConfig`` (older files name the prey by ``prey_ties``);
    the raw value if it is not one."""
    from pursuit_env.config import PursuitConfig

    try:
        return PursuitConfig.from_dict(dict(saved))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return saved


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 user error, 130 interrupted)."""
    from pursuit_common.signals import RunInterrupted

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:2] == ["experiment", "learners"]:
        # Its own parser: it trains the baselines too, so it lives here, above both packages.
        from pursuit.learners import cli as learners_cli

        return learners_cli.main(argv[2:])
    parser = build_parser()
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
