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


def _marl_algos() -> tuple[str, ...]:
    from baselines.marl_algorithms import ALGOS

    return ALGOS


def _marl_budgets() -> list[tuple[str, int]]:
    from baselines.marl_algorithms import REGISTRY

    return [(name, a.agent_steps) for name, a in REGISTRY.items()]


#: The MARL algorithms (one file each in baselines/marl_algorithms).
MARL_ALGOS = _marl_algos()


def cmd_train(args: argparse.Namespace) -> int:
    """``pursuit baseline train ALGO``: an SB3 agent (ppo, dqn) or a MARL algorithm."""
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


def marl_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`~baselines.marl.MarlConfig` settings given on the command line (unset
    flags left out); ``--set`` keys of the algorithm's own settings go into ``options``."""
    from baselines.marl import MarlConfig
    from baselines.marl_algorithms import get

    if args.warm_start not in (None, "none"):
        raise UsageError(f"--warm-start is for PPO; {args.algo} learns from scratch")
    if args.vec != "native":
        raise UsageError(f"--vec is for PPO and DQN; {args.algo} steps the native batched env")
    if args.eval_every is not None or args.eval_episodes is not None:
        raise UsageError(f"--eval-every / --eval-episodes are for PPO and DQN; {args.algo} evaluates "
                         "every eval_every iterations on eval_episodes episodes (--set eval_every=K)")
    own = get(args.algo).settings
    fields = {f.name for f in dataclasses.fields(MarlConfig)} - {"algo", "game"}
    opts: dict[str, Any] = {}
    options: dict[str, Any] = {}
    for k, v in _parse_sets(args.set).items():
        if k in own:
            options[k] = v
        elif k in fields:
            opts[k] = v
        else:
            raise UsageError(f"--set: unknown key {k!r} for {args.algo}; allowed: "
                             f"{sorted(fields | set(own))}")
    if options:
        opts["options"] = {**opts.get("options", {}), **options}
    # A flag and a --set of the same field: honour whichever is given, refuse a conflict.
    for flag, key in (("timesteps", "agent_steps"), ("n_worlds", "n_worlds"), ("reward", "reward"),
                      ("curriculum", "curriculum"), ("seed", "seed")):
        value = _flag_or_set(args, opts, flag, key)
        if value is not None:
            opts[key] = value
    game = game_options(args)
    if args.config is not None or game:
        default = PursuitConfig().to_dict()
        opts["game"] = {k: v for k, v in game_config(args).to_dict().items() if v != default.get(k)}
    return opts


def marl_config(args: argparse.Namespace, saved: dict[str, Any] | None = None) -> Any:
    """The :class:`~baselines.marl.MarlConfig` of ``pursuit baseline train <marl algo>``: the
    flags over the defaults, or (``saved``, a run's ``config.json``) over the run's own
    settings, where only :data:`baselines.marl.RESUMABLE` may change."""
    from baselines.marl import RESUMABLE, MarlConfig

    given = marl_overrides(args)
    if saved is None:
        return MarlConfig(algo=args.algo, **given)
    run = MarlConfig.from_dict(saved)
    if run.algo != args.algo:
        raise UsageError(f"--resume: the run in --out trained {run.algo}, not {args.algo}")
    new = MarlConfig.from_dict({**run.to_dict(), **given})
    old_d, new_d = run.to_dict(), new.to_dict()
    changed = sorted(k for k in new_d if k not in RESUMABLE and new_d[k] != old_d[k])
    if changed:
        k = changed[0]
        raise UsageError(f"--resume: {k} is {old_d[k]!r} in the run, {new_d[k]!r} given; a resumed "
                         f"run keeps its settings (only {', '.join(RESUMABLE)} may change)")
    return new


def _saved_config(out: Path) -> dict[str, Any]:
    from pursuit_common.schema import read_json

    return read_json(out / "config.json", f"{out / 'config.json'}", kind=dict)


def cmd_train_marl(args: argparse.Namespace) -> int:
    """``pursuit baseline train <marl algo>`` (BenchMARL; the marl extra)."""
    try:
        from baselines import marl
    except ImportError as exc:
        raise UsageError(f"{args.algo} needs the marl extra (pip install -e '.[marl]'): {exc}") from None
    out = Path(args.out)
    if args.resume and not out.is_dir():
        raise UsageError(f"--resume: {out} does not exist; start a run with --out {out}")
    from baselines.run_folders import program
    from pursuit_common.runfolder import locked

    # Claimed like ``pursuit evolve``'s folders: another program's or a user's files are
    # refused untouched, and a second run on the folder stops at once.
    # The settings: the flags (a fresh run), or the folder's own config.json (--resume).
    cfg: list[Any] = []
    with locked(out, program(args.algo), fresh=True,
                check=lambda o: cfg.append(_check_marl_folder(o, args))):
        summary = marl.train(cfg[0], out, resume=args.resume, progress=not args.no_progress)
    tr, cr = summary["team_reward"], summary["capture_rate"]
    print(f"saved {out / 'model.npz'} + model.json ({args.algo}, {summary['agent_steps']:,} agent-steps, "
          f"{summary['wall_seconds']:.0f} s); held out ({summary['eval_episodes']} episodes, seed "
          f"{summary['eval_seed']}): team reward {tr['mean']:.2f} [{tr['ci_low']:.2f}, "
          f"{tr['ci_high']:.2f}], capture rate {cr['mean']:.1%}")
    return 0


def _check_marl_folder(out: Path, args: argparse.Namespace) -> Any:
    """Under the lock: ``out`` may take this MARL run (fresh, ``--force`` or ``--resume``);
    returns the run's :class:`~baselines.marl.MarlConfig`."""
    from baselines import marl
    from baselines.run_folders import program
    from pursuit_common.runfolder import check_fresh

    ck = out / marl.CHECKPOINT
    # Finished: the model is written and its checkpoint removed (a run killed while
    # writing its final files keeps the checkpoint, and --resume completes it).
    finished = (out / "model.json").exists() and not ck.exists()
    if args.resume:
        if finished:
            raise UsageError(f"--resume: {out} holds a finished run (model.json); give a new --out "
                             "(or --force without --resume to train it again from scratch)")
        if not ck.is_file():
            raise UsageError(f"--resume: {ck} does not exist; start a run with --out {out}")
        return marl_config(args, _saved_config(out))
    if args.force:
        ck.unlink(missing_ok=True)  # this learner's own files only (the claim refused anything else)
        return marl_config(args)
    if finished or ck.exists():
        what = ("a finished run (model.json); give a new --out or pass --force to train again"
                if finished else "an unfinished run; continue it with --resume, pass --force "
                "to start again, or give a new --out")
        raise UsageError(f"{out} already holds {what}")
    check_fresh(out, program(args.algo))
    return marl_config(args)


def _saved_config(out: Path) -> dict[str, Any]:
    from pursuit_common.schema import read_json

    return read_json(out / "config.json", f"{out / 'config.json'}", kind=dict)


def register(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline`` (with ``train``)."""
    marl_names = ", ".join(a.upper() for a in MARL_ALGOS)
    base = sub.add_parser("baseline", help="train RL baselines: PPO, DQN (Stable-Baselines3); "
                          f"{marl_names} (BenchMARL)",
                          description="RL baselines: one policy shared by all predators.")
    bsub = base.add_subparsers(dest="baseline_command", required=True)
    tr = bsub.add_parser(
        "train", help=f"train PPO, DQN, {marl_names} and save the model",
        description="ppo, dqn: an SB3 agent; writes OUT/model.zip, OUT/model.json (algorithm, "
                    f"config, training cost) and TensorBoard logs in OUT/tb. {', '.join(MARL_ALGOS)}: "
                    "BenchMARL on the native batched env, from scratch, with the encircle "
                    "curriculum; writes OUT/model.npz (weights), OUT/model.json, metrics.csv, "
                    "reward.png, summary.json and a checkpoint (--resume).")
    tr.add_argument("algo", choices=("ppo", "dqn", *MARL_ALGOS))
    tr.add_argument("--timesteps", type=int_in(1, 10**11), default=None,
                    help="agent-steps to train (one per predator per step; default: "
                         "4,000,000 for PPO, 1,000,000 for DQN, " + ", ".join(
                             f"{steps:,} for {name.upper()}" for name, steps in _marl_budgets())
                         + ")")
    tr.add_argument("--seed", type=int_in(0, 2**32 - 1), default=None,
                    help="seeds the training worlds and the networks (default 0)")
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
                    help="MARL: continue the run in --out from its checkpoint with the settings "
                         "in its config.json (same result as an uninterrupted run); other flags "
                         "may change only --set threads / checkpoint_seconds")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--force", action="store_true", help="overwrite an existing model")
    add_config_arg(tr)
    add_game_args(tr)
    tr.set_defaults(func=cmd_train)
