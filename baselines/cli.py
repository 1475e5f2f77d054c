"""``pursuit baseline train`` and ``pursuit compare``.

torch / Stable-Baselines3 are imported only when a command needs them, so the
rest of the ``pursuit`` CLI works without the ``rl`` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from pursuit_env.config import PursuitConfig


def _usage_error(msg: str) -> Exception:
    from evolution.cli import UsageError

    return UsageError(msg)


def _add_game_args(p: argparse.ArgumentParser) -> None:
    """``--config JSON`` plus the game flags ``pursuit evolve``/``eval`` take (if available)."""
    p.add_argument("--config", default=None,
                   help="JSON file of game options (PursuitConfig fields, or a model.json)")
    try:
        from evolution.commands import _add_env_args
    except ImportError:  # pragma: no cover - the flags are a convenience
        return
    _add_env_args(p)


def game_config(args: argparse.Namespace) -> PursuitConfig:
    """``--config`` (or the default game), then the individual game flags on top."""
    cfg = load_config(args.config)
    try:
        from evolution.commands import env_options
    except ImportError:  # pragma: no cover
        return cfg
    opts = env_options(args)
    return dataclasses.replace(cfg, **opts) if opts else cfg


def load_config(path: str | None) -> PursuitConfig:
    """A :class:`PursuitConfig` from a JSON file of its fields (default config if None)."""
    if path is None:
        return PursuitConfig()
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"--config {path}: not valid JSON: {exc}") from None
    if not isinstance(d, dict):
        raise ValueError(f"--config {path}: expected a JSON object of game options")
    d = d.get("config", d) if isinstance(d.get("config"), dict) else d
    return PursuitConfig.from_dict(d)


def _int_at_least(low: int, what: str):  # noqa: ANN202 - an argparse type factory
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


_positive_int = _int_at_least(1, "a positive integer")
_seed = _int_at_least(0, "a non-negative integer")


def _parse_sets(items: list[str] | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def cmd_train(args: argparse.Namespace) -> int:
    """``pursuit baseline train {ppo,dqn}``."""
    cfg = game_config(args)
    out = Path(args.out)
    if (out / "model.zip").exists() and not args.force:
        raise _usage_error(f"{out / 'model.zip'} exists; pass --force to overwrite it")
    overrides = _parse_sets(args.set)
    if args.n_worlds is not None:
        overrides["n_worlds"] = args.n_worlds
    if args.warm_start is not None:
        overrides["warm_start"] = args.warm_start
    try:
        from baselines import sb3_agents
    except ImportError as exc:
        raise _usage_error(f"training needs the rl extra (pip install -e '.[rl]'): {exc}") from None
    meta = sb3_agents.train(args.algo, args.timesteps, seed=args.seed, out=out, vec=args.vec,
                            config=cfg, progress=not args.no_progress,
                            **({} if args.reward is None else {"reward": args.reward}),
                            **({} if args.curriculum is None else {"curriculum": args.curriculum}),
                            **overrides)
    print(f"saved {out / 'model.zip'} ({meta['algo']}, {meta['agent_steps']:,} agent-steps = "
          f"{meta['env_steps']:,} env steps, {meta['wall_seconds']:.1f} s); "
          f"TensorBoard logs in {out / 'tb'}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``pursuit compare``."""
    from baselines import compare as cmp

    cfg = game_config(args)
    out = Path(args.out)
    existing = [out / f for f in ("compare.md", "compare.csv", "compare.png") if (out / f).exists()]
    if existing and not args.force:
        raise _usage_error(f"{existing[0]} exists; pass --force to overwrite the comparison")
    specs = [s for s in (t.strip() for t in args.teams.split(",")) if s]
    if not specs:
        raise _usage_error("--teams is empty")
    teams, costs = cmp.resolve_teams(specs, cfg, seed=args.team_seed)
    for label, team in teams.items():
        meta = getattr(team, "meta", None)
        if isinstance(meta, dict) and meta.get("seed") == args.seed:
            print(f"pursuit compare: warning: {label} was trained with seed {args.seed}, the "
                  "evaluation seed; its episodes are not held out", file=sys.stderr)
        if isinstance(meta, dict) and "config" in meta and meta["config"] != cfg.to_dict():
            print(f"pursuit compare: warning: {label} was trained on another game config "
                  f"({meta['config']})", file=sys.stderr)
    rows = cmp.compare(teams, cfg, args.episodes, args.seed, out, costs, batch=args.batch)
    print((out / "compare.md").read_text(), end="")
    print(f"wrote {out / 'compare.md'}, {out / 'compare.csv'}, {out / 'compare.png'} "
          f"({len(rows)} teams)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline`` (with ``train``) and ``compare``."""
    from baselines.compare import EVAL_SEED

    base = sub.add_parser("baseline", help="train RL baselines (PPO, DQN) with Stable-Baselines3",
                          description="RL baselines: one policy shared by all predators.")
    bsub = base.add_subparsers(dest="baseline_command", required=True)
    tr = bsub.add_parser(
        "train", help="train PPO or DQN and save the model",
        description="Train an SB3 agent; writes OUT/model.zip, OUT/model.json (algorithm, "
                    "config, training cost) and TensorBoard logs in OUT/tb.")
    tr.add_argument("algo", choices=("ppo", "dqn"))
    tr.add_argument("--timesteps", type=_positive_int, default=None,
                    help="agent-steps to train (one per predator per step; default: "
                         "4,000,000 for PPO, 1,000,000 for DQN)")
    tr.add_argument("--seed", type=_seed, default=0)
    tr.add_argument("--out", required=True, help="output directory")
    tr.add_argument("--vec", choices=("native", "supersuit"), default="native",
                    help="vector env route (default: native, the batched core)")
    tr.add_argument("--n-worlds", type=_positive_int, default=None,
                    help="parallel worlds (default: 32 for PPO, 4 for DQN)")
    tr.add_argument("--reward", choices=("own", "team"), default=None,
                    help="own: each predator's reward; team: the world's mean reward "
                         "(default: own)")
    tr.add_argument("--curriculum", default=None, metavar="NAME|JSON|FILE",
                    help="train stage by stage: a name (none, random-ties), a JSON list of stages "
                         "such as '[{\"fraction\": 0.4, \"game\": {\"prey_ties\": \"random\"}}, "
                         "{\"fraction\": 0.6}]', or a file holding one (default: none)")
    tr.add_argument("--warm-start", choices=("none", "greedy", "distributed"), default=None,
                    help="PPO: imitate this scripted team (behaviour cloning) before RL; "
                         "none trains from scratch (default: greedy)")
    tr.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a hyper-parameter, e.g. --set ent_coef=0.05 (repeatable)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--force", action="store_true", help="overwrite an existing model")
    _add_game_args(tr)
    tr.set_defaults(func=cmd_train)

    cp = sub.add_parser(
        "compare", help="compare teams on the same held-out seeds (table + plot)",
        description="Evaluate teams on the same episodes; writes OUT/compare.md, compare.csv "
                    "and compare.png. Team specs: a scripted name (random, greedy, distributed, "
                    "distributed:nearest ...), a saved SB3 model (.zip or its directory), or an "
                    "evolved team (via evolution.teams); prefix LABEL= to name a row.")
    cp.add_argument("--teams", default="random,greedy,distributed",
                    help="comma-separated team specs (default: random,greedy,distributed)")
    cp.add_argument("--episodes", type=_positive_int, default=1000)
    cp.add_argument("--seed", type=_seed, default=EVAL_SEED,
                    help=f"evaluation seed (default {EVAL_SEED}, held out from training)")
    cp.add_argument("--team-seed", type=_seed, default=0,
                    help="seed of the scripted teams' own random choices")
    cp.add_argument("--out", default="results/compare", help="output directory")
    cp.add_argument("--batch", type=_positive_int, default=256, help="worlds per batch")
    cp.add_argument("--force", action="store_true", help="overwrite an existing comparison")
    _add_game_args(cp)
    cp.set_defaults(func=cmd_compare)
