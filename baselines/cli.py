"""``pursuit baseline train``, and the ``--config`` game file that it and ``pursuit compare``
accept (``pursuit eval`` takes the game flags alone).

torch / Stable-Baselines3 are imported only when a command needs them, so the
rest of the ``pursuit`` CLI works without the ``rl`` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from baselines import scripted
from pursuit_common.cli_args import UsageError, int_in
from pursuit_env.cli_args import add_game_args, game_options
from pursuit_env.config import PursuitConfig


def add_config_arg(p: argparse.ArgumentParser) -> None:
    """``--config JSON``: a file of game options, under the individual game flags."""
    p.add_argument("--config", default=None,
                   help="JSON file of game options (PursuitConfig fields, or a model.json)")


def game_config(args: argparse.Namespace) -> PursuitConfig:
    """``--config`` (or the default game), then the individual game flags on top."""
    cfg = load_config(args.config)
    opts = game_options(args)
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
        raise UsageError(f"{out / 'model.zip'} exists; pass --force to overwrite it")
    overrides = _parse_sets(args.set)
    if args.n_worlds is not None:
        overrides["n_worlds"] = args.n_worlds
    if args.warm_start is not None:
        overrides["warm_start"] = args.warm_start
    from baselines.checks import check_overrides

    check_overrides(args.algo, overrides)
    try:
        from baselines import sb3_agents
    except ImportError as exc:
        raise UsageError(f"training needs the rl extra (pip install -e '.[rl]'): {exc}") from None
    meta = sb3_agents.train(args.algo, args.timesteps, seed=args.seed, out=out, vec=args.vec,
                            config=cfg, progress=not args.no_progress,
                            **({} if args.reward is None else {"reward": args.reward}),
                            **({} if args.curriculum is None else {"curriculum": args.curriculum}),
                            **overrides)
    print(f"saved {out / 'model.zip'} ({meta['algo']}, {meta['agent_steps']:,} agent-steps = "
          f"{meta['env_steps']:,} env steps, {meta['wall_seconds']:.1f} s); "
          f"TensorBoard logs in {out / 'tb'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline`` (with ``train``)."""
    base = sub.add_parser("baseline", help="train RL baselines (PPO, DQN) with Stable-Baselines3",
                          description="RL baselines: one policy shared by all predators.")
    bsub = base.add_subparsers(dest="baseline_command", required=True)
    tr = bsub.add_parser(
        "train", help="train PPO or DQN and save the model",
        description="Train an SB3 agent; writes OUT/model.zip, OUT/model.json (algorithm, "
                    "config, training cost) and TensorBoard logs in OUT/tb.")
    tr.add_argument("algo", choices=("ppo", "dqn"))
    tr.add_argument("--timesteps", type=int_in(1, 10**12), default=None,
                    help="agent-steps to train (one per predator per step; default: "
                         "4,000,000 for PPO, 1,000,000 for DQN)")
    tr.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0)
    tr.add_argument("--out", required=True, help="output directory")
    tr.add_argument("--vec", choices=("native", "supersuit"), default="native",
                    help="vector env route (default: native, the batched core)")
    tr.add_argument("--n-worlds", type=int_in(1, 100_000), default=None,
                    help="parallel worlds (default: 32 for PPO, 4 for DQN)")
    tr.add_argument("--reward", choices=("own", "team"), default=None,
                    help="own: each predator's reward; team: the world's mean reward "
                         "(default: own)")
    tr.add_argument("--curriculum", default=None, metavar="NAME|JSON|FILE",
                    help="train stage by stage: a name (none, random-ties), a JSON list of stages "
                         "such as '[{\"fraction\": 0.4, \"game\": {\"prey_policy\": \"random_ties\"}}, "
                         "{\"fraction\": 0.6}]', or a file holding one (default: none)")
    tr.add_argument("--warm-start", choices=("none", *scripted.TEACHERS), default=None,
                    help="PPO: imitate this scripted team (behaviour cloning) before RL; "
                         "none trains from scratch (default: greedy)")
    tr.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a hyper-parameter, e.g. --set ent_coef=0.05 (repeatable)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--force", action="store_true", help="overwrite an existing model")
    add_config_arg(tr)
    add_game_args(tr)
    tr.set_defaults(func=cmd_train)
