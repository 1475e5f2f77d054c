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
    return cfg.replace(opts) if opts else cfg


def load_config(path: str | None) -> PursuitConfig:
    """A :class:`PursuitConfig` from a JSON file of its fields (default config if None)."""
    if path is None:
        return PursuitConfig()
    from pursuit_common.schema import read_json

    d = read_json(Path(path), f"--config {path}", kind=dict)
    d = d.get("config", d) if isinstance(d.get("config"), dict) else d
    return PursuitConfig.from_dict(d)


def _parse_sets(items: list[str] | None) -> dict[str, Any]:
    from pursuit_common.schema import MAX_JSON_DEPTH, json_depth

    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        if json_depth(v) > MAX_JSON_DEPTH:
            raise ValueError(f"--set {k.strip()}: the value nests deeper than {MAX_JSON_DEPTH} "
                             "levels")
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


MARL_ALGOS = ("mappo", "ippo", "qmix")


def cmd_train(args: argparse.Namespace) -> int:
    """``pursuit baseline train {ppo,dqn,mappo,ippo,qmix}``."""
    if args.algo in MARL_ALGOS:
        return cmd_train_marl(args)
    if args.resume:
        raise UsageError("--resume is for mappo, ippo and qmix (SB3 runs have no checkpoints)")
    if args.eval_episodes is not None and not args.eval_every:
        raise UsageError("--eval-episodes needs --eval-every (the held-out evaluations' interval)")
    cfg = game_config(args)
    out = Path(args.out)
    overrides = _parse_sets(args.set)
    seed = _flag_or_set(args, overrides, "seed", "seed", default=0)
    n_worlds = _flag_or_set(args, overrides, "n_worlds", "n_worlds")
    if n_worlds is not None:
        overrides["n_worlds"] = n_worlds
    if args.warm_start is not None:
        overrides["warm_start"] = args.warm_start
    from baselines.checks import check_overrides

    check_overrides(args.algo, overrides)
    try:
        from baselines import sb3_agents
    except ImportError as exc:
        raise UsageError(f"training needs the rl extra (pip install -e '.[rl]'): {exc}") from None
    from baselines.run_folders import program
    from pursuit_common.runfolder import locked

    prog = program(args.algo)
    # --force trains again over this learner's own files only: another program's or a
    # user's folder is refused untouched by the claim itself.
    with locked(out, prog, fresh=True, check=(lambda o: None) if args.force else None):
        meta = sb3_agents.train(args.algo, args.timesteps, seed=seed, out=out, vec=args.vec,
                                config=cfg, progress=not args.no_progress,
                                **({} if args.reward is None else {"reward": args.reward}),
                                **({} if args.curriculum is None
                                   else {"curriculum": args.curriculum}),
                                eval_every=args.eval_every or 0,
                                **({} if args.eval_episodes is None
                                   else {"eval_episodes": args.eval_episodes}),
                                **overrides)
    print(f"saved {out / 'model.zip'} ({meta['algo']}, {meta['agent_steps']:,} agent-steps = "
          f"{meta['env_steps']:,} env steps, {meta['wall_seconds']:.1f} s); "
          f"TensorBoard logs in {out / 'tb'}")
    return 0


def _flag_or_set(args: argparse.Namespace, sets: dict[str, Any], flag: str, key: str,
                 default: Any = None) -> Any:
    """The value of ``--FLAG`` or of ``--set KEY=...`` (removed from ``sets``), whichever
    is given; both with different values is a one-line error, neither is ``default``."""
    given = getattr(args, flag)
    if key not in sets:
        return default if given is None else given
    value = sets.pop(key)
    dashed = "--" + flag.replace("_", "-")
    if given is not None and value != given:
        raise UsageError(f"--set {key}={value!r} conflicts with {dashed} {given!r}; give one "
                         "of them")
    return value


def marl_config(args: argparse.Namespace) -> Any:
    """The :class:`~baselines.marl.MarlConfig` of ``pursuit baseline train mappo|ippo|qmix``."""
    from baselines.marl import MarlConfig

    if args.warm_start not in (None, "none"):
        raise UsageError(f"--warm-start is for PPO; {args.algo} learns from scratch")
    if args.vec != "native":
        raise UsageError(f"--vec is for PPO and DQN; {args.algo} steps the native batched env")
    if args.eval_every is not None or args.eval_episodes is not None:
        raise UsageError(f"--eval-every / --eval-episodes are for PPO and DQN; {args.algo} evaluates "
                         "every eval_every iterations on eval_episodes episodes (--set eval_every=K)")
    game = game_config(args)
    fields = {f.name for f in dataclasses.fields(MarlConfig)} - {"algo", "game"}
    sets = _parse_sets(args.set)
    unknown = sorted(set(sets) - fields)
    if unknown:
        raise UsageError(f"--set: unknown key(s) {unknown} for {args.algo}; allowed: {sorted(fields)}")
    opts: dict[str, Any] = dict(sets)
    # A flag and a --set of the same field: honour whichever is given, refuse a conflict.
    for flag, key in (("timesteps", "agent_steps"), ("n_worlds", "n_worlds"), ("reward", "reward"),
                      ("curriculum", "curriculum"), ("seed", "seed")):
        value = _flag_or_set(args, opts, flag, key)
        if value is not None:
            opts[key] = value
    default = PursuitConfig().to_dict()
    opts["game"] = {k: v for k, v in game.to_dict().items() if v != default.get(k)}
    return MarlConfig(algo=args.algo, **opts)


def cmd_train_marl(args: argparse.Namespace) -> int:
    """``pursuit baseline train mappo|ippo|qmix`` (BenchMARL; the marl extra)."""
    try:
        from baselines import marl
    except ImportError as exc:
        raise UsageError(f"{args.algo} needs the marl extra (pip install -e '.[marl]'): {exc}") from None
    cfg = marl_config(args)
    out = Path(args.out)
    if args.resume and not out.is_dir():
        raise UsageError(f"--resume: {out} does not exist; start a run with --out {out}")
    from baselines.run_folders import program
    from pursuit_common.runfolder import locked

    # Claimed like ``pursuit evolve``'s folders: another program's or a user's files are
    # refused untouched, and a second run on the folder stops at once.
    with locked(out, program(args.algo), fresh=True, check=lambda o: _check_marl_folder(o, args)):
        summary = marl.train(cfg, out, resume=args.resume, progress=not args.no_progress)
    tr, cr = summary["team_reward"], summary["capture_rate"]
    print(f"saved {out / 'model.npz'} + model.json ({args.algo}, {summary['agent_steps']:,} agent-steps, "
          f"{summary['wall_seconds']:.0f} s); held out ({summary['eval_episodes']} episodes, seed "
          f"{summary['eval_seed']}): team reward {tr['mean']:.1f} [{tr['ci_low']:.1f}, "
          f"{tr['ci_high']:.1f}], capture rate {cr['mean']:.0%}")
    return 0


def _check_marl_folder(out: Path, args: argparse.Namespace) -> None:
    """Under the lock: ``out`` may take this MARL run (fresh, ``--force`` or ``--resume``)."""
    from baselines import marl
    from baselines.run_folders import program
    from pursuit_common.runfolder import check_fresh

    ck = out / marl.CHECKPOINT
    finished = (out / "model.json").exists()
    if args.resume:
        if finished:
            raise UsageError(f"--resume: {out} holds a finished run (model.json); give a new --out "
                             "(or --force without --resume to train it again from scratch)")
        if not ck.is_file():
            raise UsageError(f"--resume: {ck} does not exist; start a run with --out {out}")
        return
    if args.force:
        return  # this learner's own files only (the claim refused anything else)
    if finished or ck.exists():
        what = ("a finished run (model.json); give a new --out or pass --force to train again"
                if finished else "an unfinished run; continue it with --resume, pass --force "
                "to start again, or give a new --out")
        raise UsageError(f"{out} already holds {what}")
    check_fresh(out, program(args.algo))


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline`` (with ``train``)."""
    base = sub.add_parser("baseline", help="train RL baselines: PPO, DQN (Stable-Baselines3); MAPPO, "
                          "IPPO, QMIX (BenchMARL)",
                          description="RL baselines: one policy shared by all predators.")
    bsub = base.add_subparsers(dest="baseline_command", required=True)
    tr = bsub.add_parser(
        "train", help="train PPO, DQN, MAPPO, IPPO or QMIX and save the model",
        description="ppo, dqn: an SB3 agent; writes OUT/model.zip, OUT/model.json (algorithm, "
                    "config, training cost) and TensorBoard logs in OUT/tb. mappo, ippo, qmix: "
                    "BenchMARL on the native batched env, from scratch, with the encircle "
                    "curriculum; writes OUT/model.npz (weights), OUT/model.json, metrics.csv, "
                    "reward.png, summary.json and a checkpoint (--resume).")
    tr.add_argument("algo", choices=("ppo", "dqn", *MARL_ALGOS))
    tr.add_argument("--timesteps", type=int_in(1, 10**11), default=None,
                    help="agent-steps to train (one per predator per step; default: "
                         "4,000,000 for PPO, 1,000,000 for DQN, 20,000,000 for MAPPO / IPPO, "
                         "10,000,000 for QMIX)")
    tr.add_argument("--seed", type=int_in(0, 2**32 - 1), default=None,
                    help="seeds the training (default 0; or --set seed=N)")
    tr.add_argument("--out", required=True, help="output directory")
    tr.add_argument("--vec", choices=("native", "supersuit"), default="native",
                    help="vector env route (default: native, the batched core)")
    tr.add_argument("--n-worlds", type=int_in(1, 100_000), default=None,
                    help="parallel worlds (default: 32 for PPO, 4 for DQN, 100 for MARL)")
    tr.add_argument("--reward", choices=("own", "team"), default=None,
                    help="own: each predator's reward; team: the world's mean reward "
                         "(default: own for PPO / DQN, team for MARL)")
    tr.add_argument("--curriculum", default=None, metavar="NAME|JSON|FILE",
                    help="train stage by stage: a name (none, random-ties, encircle), a JSON list of stages "
                         "such as '[{\"fraction\": 0.4, \"game\": {\"prey_policy\": \"random_ties\"}}, "
                         "{\"fraction\": 0.6}]', or a file holding one (default: none for PPO / "
                         "DQN, encircle for MARL)")
    tr.add_argument("--warm-start", choices=("none", *scripted.TEACHERS), default=None,
                    help="PPO: imitate this scripted team (behaviour cloning) before RL; "
                         "none trains from scratch (default: greedy)")
    tr.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="override a hyper-parameter, e.g. --set ent_coef=0.05 (repeatable; MARL: "
                         "any baselines.marl.MarlConfig field, e.g. --set lr=1e-3)")
    tr.add_argument("--eval-every", type=int_in(1, 10**11), default=None, metavar="AGENT_STEPS",
                    help="PPO / DQN: evaluate the model on held-out episodes every so many "
                         "agent-steps and at the end, into OUT/metrics.csv (default: none; MARL "
                         "runs always evaluate, every eval_every iterations)")
    tr.add_argument("--eval-episodes", type=int_in(1, 1_000_000), default=None,
                    help="PPO / DQN: episodes of each held-out evaluation (default 200)")
    tr.add_argument("--resume", action="store_true",
                    help="MARL: continue the run in --out from its checkpoint (same result as an "
                         "uninterrupted run)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--force", action="store_true", help="overwrite an existing model")
    add_config_arg(tr)
    add_game_args(tr)
    tr.set_defaults(func=cmd_train)
