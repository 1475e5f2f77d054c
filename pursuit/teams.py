"""The team registry: every team spec the ``pursuit`` command accepts, resolved in one place.

A *team spec* is a string, optionally prefixed ``LABEL=``:

=========================  ====================================================
spec                       team
=========================  ====================================================
a scripted team's name     ``random``, ``greedy``, ``distributed``, ...: every key
(``NAME[:VARIANT]``)       of ``baselines.scripted.SCRIPTED_TEAMS``, with variants
                           such as ``distributed:nearest`` (``make_team``)
``PATH.zip`` or a folder   a saved Stable-Baselines3 model (needs the ``rl``
with ``model.zip``         extra); label: its algorithm; cost from its sidecar
a folder with              a MAPPO / IPPO / QMIX policy (``baselines.marl_policy``:
``model.npz``              weights only and a checked sidecar; no torch needed);
                           label: its algorithm; cost from its sidecar
a folder with              a saved RLlib PPO policy (``baselines.rllib_agents``;
``rllib.json``             needs ``ray[rllib]`` and ``trust_model``: RLlib
                           checkpoints load through pickle); label ``RLlib PPO``
a run folder or            an evolved team (``evolution.teams.EvolvedTeam``);
``team.npz``               cost from the run's ``summary.json``
=========================  ====================================================

:func:`resolve` returns a :class:`Team`; :func:`load_team` is the short form
that ``pursuit eval`` uses, :func:`resolve_teams` the list form of
``pursuit compare``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines import scripted
from evolution.teams import EvolvedTeam, check_team_fits
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import TeamPolicy


@dataclass
class Team:
    """A resolved team spec.

    Attributes:
        label: row name (``LABEL=`` prefix, else derived from the spec).
        policy: the team policy ``policy(obs, state) -> actions``.
        config: the game to play it on: the one asked for, else an evolved
            team's own game, else the default game.
        cost: training cost (``env_steps``, ``agent_steps``, ``wall_seconds``,
            ``cpu_seconds``) for learned teams, when known.
    """

    label: str
    policy: TeamPolicy
    config: PursuitConfig
    cost: dict[str, Any] | None = None


def split_label(spec: str) -> tuple[str | None, str]:
    """``"label=spec"`` -> (label, spec); a bare spec -> (None, spec)."""
    if "=" in spec:
        label, rest = spec.split("=", 1)
        if label and "/" not in label and os.sep not in label:
            return label, rest
    return None, spec


def _is_sb3_model(spec: str) -> bool:
    p = Path(spec)
    return p.suffix == ".zip" or (p.is_dir() and ((p / "model.zip").exists()
                                                  or (p / "model.json").exists()))


#: Game options that set a network's inputs: a saved team's own values are the only ones it reads.
INPUT_OPTIONS = ("observation", "sensor_range")


def own_game(saved: PursuitConfig, options: dict[str, Any] | None, source: str) -> PursuitConfig:
    """A saved team's game with ``options`` (game flags) laid over it.

    ``source`` names the file the game was read from. An option that changes
    the network's inputs (:data:`INPUT_OPTIONS`) away from the saved value is
    an error naming the flag and the saved value.
    """
    options = dict(options or {})
    for name in INPUT_OPTIONS:
        if name in options and options[name] != getattr(saved, name):
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"{name} {options[name]!r} (given by {flag}) conflicts with {source}: "
                             f"the team was trained with {name} {getattr(saved, name)!r} and its "
                             f"network reads those inputs; drop {flag} (the saved game is used "
                             f"by default)")
    return saved.replace(options) if options else saved


def saved_game(saved: PursuitConfig, config: PursuitConfig | None,
               options: dict[str, Any] | None, source: str, body: str,
               own_inputs: bool = False) -> PursuitConfig:
    """The game a saved team (trained on ``saved``, read from ``source``) plays.

    Without ``config``: its own game with the game flags ``options`` laid over
    it (:func:`own_game`, ``pursuit eval``). With ``config`` (one game for
    every team, ``pursuit compare``): that game, whose inputs
    (:data:`INPUT_OPTIONS`) must be the saved ones; where they differ the team
    reads its own inputs if ``own_inputs`` (observations are a view of the
    world: placements and moves stay those of ``config``), else it is an error
    naming the flags that would fit.
    """
    if config is None:
        return own_game(saved, options, source)
    diff = [n for n in INPUT_OPTIONS if getattr(saved, n) != getattr(config, n)]
    if not diff:
        return config
    if own_inputs:
        return config.replace({n: getattr(saved, n) for n in diff})
    mine = ", ".join(f"{n} {getattr(saved, n)!r}" for n in diff)
    theirs = ", ".join(f"{n} {getattr(config, n)!r}" for n in diff)
    flags = " ".join(f"--{n.replace('_', '-')} {getattr(saved, n)}" for n in diff)
    raise ValueError(f"team {body!r} reads the inputs of {mine} ({source}) but the game gives "
                     f"{theirs}: pass {flags}")


def resolve(spec: str, config: PursuitConfig | None = None, seed: int = 0,
            trust_model: bool = False, options: dict[str, Any] | None = None,
            own_inputs: bool = False) -> Team:
    """Resolve one team spec (see the module docstring).

    The game: ``config`` if given (``pursuit compare`` plays every team on one
    game); else a saved team's own game (an SB3 ``model.json``, a MARL
    ``model.json``, an ``rllib.json``, an evolved run's config) or the default
    game for scripted teams, with ``options`` (the game flags given,
    ``pursuit eval``) laid over it (:func:`own_game`). Every kind plays the
    game so chosen, or the call raises ValueError in one line naming the flag
    that does not fit (:func:`saved_game`; ``own_inputs`` as there).

    ``seed`` seeds the team's own random choices (scripted teams, tie draws,
    sampled actions). ``trust_model`` lets an SB3 zip without its
    ``model.json`` sidecar load through SB3's own loader, which unpickles
    (runs) code stored in the file (``baselines.model_files``). An evolved
    team asked to play another game than its own is checked to fit it
    (``evolution.teams.check_team_fits``).
    """
    label, body = split_label(spec.strip())
    if not body:
        raise ValueError(f"empty team spec {spec!r}")
    if config is not None and options:
        raise ValueError("give config or options, not both")
    # Scripted teams read any observation layout: the default game, flags laid over it.
    cfg = config or PursuitConfig().replace(options)
    head = body.split(":", 1)[0]
    if head in scripted.SCRIPTED_TEAMS:
        return Team(label or body, scripted.make_team(body, cfg, seed), cfg)
    path = Path(body)
    from baselines import marl_policy, rllib_agents

    if marl_policy.is_marl_model(path):
        _, saved = marl_policy.load_policy(path, None, seed)
        folder = path.parent if path.name in ("model.json", "model.npz") else path
        game = saved_game(saved, config, options, str(folder / "model.json"), body, own_inputs)
        policy, game = marl_policy.load_policy(path, game, seed)
        return Team(label or policy.meta["algo"].upper(), policy, game,
                    marl_policy.training_cost(path))

    if rllib_agents.is_rllib_model(path):
        if not trust_model:
            raise ValueError(f"team {body!r} is an RLlib checkpoint, whose module loads through "
                             "pickle (it can run code stored in the files): pass --trust-model "
                             "(trust_model=True) for a checkpoint you made yourself")
        game = saved_game(rllib_agents.config_of(path), config, options,
                          str(path / rllib_agents.SIDECAR if path.is_dir() else path), body,
                          own_inputs)
        try:
            policy = rllib_agents.load_policy(path, game, seed=seed)
        except ImportError as exc:
            raise ValueError(f"team {body!r} is a saved RLlib model, which needs ray[rllib] and "
                             f"torch: {exc}") from None
        return Team(label or "RLlib PPO", policy, game, rllib_agents.training_cost(body) or None)
    if _is_sb3_model(body):
        try:
            from baselines import sb3_agents
        except ImportError as exc:
            raise ValueError(f"team {body!r} is a saved SB3 model, which needs the rl extra "
                             f"(torch, stable-baselines3): {exc}") from None
        # The model's own game from its sidecar (older sidecars without one: the default).
        saved = sb3_agents.config_of(body)
        if saved is not None:
            cfg = saved_game(saved, config, options,
                             str(sb3_agents.sidecar_path(sb3_agents.resolve_model_path(body))),
                             body, own_inputs)
        policy = sb3_agents.load_policy(body, cfg, seed=seed, trust=trust_model)
        meta = getattr(policy, "meta", {})
        return Team(label or str(meta.get("algo", "sb3")).upper(), policy, cfg,
                    sb3_agents.training_cost(body) or None)
    if path.is_dir() or path.suffix == ".npz":
        team = EvolvedTeam.load(path, seed)
        game = saved_game(team.env, config, options, str(path), body, own_inputs)
        if game != team.env:
            check_team_fits(team.genomes, team.env, game)
            team = EvolvedTeam(team.genomes, team.spec, game, seed)
        return Team(label or f"evolved:{_evolved_name(body)}", team, team.env,
                    evolved_cost(path))
    names = ", ".join(scripted.SCRIPTED_TEAMS)
    raise ValueError(f"unknown team {body!r}: give one of {names}, an SB3 .zip model, "
                     f"or an evolved run folder / team.npz")


def load_team(spec: str, config: PursuitConfig | None = None, seed: int = 0,
              trust_model: bool = False, options: dict[str, Any] | None = None
              ) -> tuple[TeamPolicy, PursuitConfig]:
    """``(policy, game)`` of a team spec (:func:`resolve` without label and cost)."""
    team = resolve(spec, config, seed, trust_model, options)
    return team.policy, team.config


def resolve_teams(specs: list[str], config: PursuitConfig, seed: int = 0,
                  trust_model: bool = False, own_inputs: bool = False
                  ) -> tuple[dict[str, TeamPolicy], dict[str, dict]]:
    """Resolve every spec on one game; repeated labels get ``#2``, ``#3`` suffixes.

    Returns ``(teams, costs)``: label -> policy, label -> training cost. With
    ``own_inputs`` a saved model reads its own inputs (:func:`saved_game`);
    :func:`resolve_games` gives each label's game.
    """
    return _resolve_all(specs, config, seed, trust_model, own_inputs)[:2]


def resolve_games(specs: list[str], config: PursuitConfig, seed: int = 0,
                  trust_model: bool = False, own_inputs: bool = False
                  ) -> tuple[dict[str, TeamPolicy], dict[str, dict], dict[str, PursuitConfig]]:
    """:func:`resolve_teams` plus label -> the game the team plays (``pursuit compare``)."""
    return _resolve_all(specs, config, seed, trust_model, own_inputs)


def _resolve_all(specs: list[str], config: PursuitConfig, seed: int, trust_model: bool,
                 own_inputs: bool
                 ) -> tuple[dict[str, TeamPolicy], dict[str, dict], dict[str, PursuitConfig]]:
    teams: dict[str, TeamPolicy] = {}
    costs: dict[str, dict] = {}
    games: dict[str, PursuitConfig] = {}
    for spec in specs:
        team = resolve(spec, config, seed, trust_model, own_inputs=own_inputs)
        label, base, k = team.label, team.label, 2
        while label in teams:
            label = f"{base} #{k}"
            k += 1
        teams[label] = team.policy
        games[label] = team.config
        if team.cost:
            costs[label] = team.cost
    return teams, costs, games


def _evolved_name(spec: str) -> str:
    p = Path(spec)
    return p.parent.name if p.name == "team.npz" else (p.stem if p.suffix else p.name)


def _times(v: Any, k: int) -> Any:
    return v * k if isinstance(v, int) and not isinstance(v, bool) else v


def evolved_cost(path: Path) -> dict[str, Any] | None:
    """Training cost of an evolved team from its run folder.

    ``summary.json`` records ``env_steps``, ``agent_steps``, ``wall_seconds``
    (older folders: ``wall_seconds_this_session``) and ``cpu_seconds`` (not
    in older folders: then unknown). The steps are those of every restart
    (``env_steps_all_restarts``; older folders: ``env_steps`` x the restarts'
    count), since the team is the best of them all. Without
    recorded steps they are derived from ``config.json``: the episodes the
    generations played (:meth:`EvolveConfig.episodes_per_generation_played`)
    plus the final pick of the best team (``population x final_episodes``),
    ``max_cycles`` steps each.
    """
    from evolution import files

    folder = path if path.is_dir() else path.parent
    if not (folder / "summary.json").is_file():
        return None
    # ``env_steps`` counts one restart's play; the team cost every restart's
    summary = files.read_summary(folder / "summary.json")  # a damaged one: one-line error
    count = summary.get("restarts", {}).get("count", 1) if isinstance(summary.get("restarts"), dict) else 1
    scale = count if isinstance(count, int) and count > 1 else 1
    cost = {"env_steps": summary.get("env_steps_all_restarts", _times(summary.get("env_steps"), scale)),
            "agent_steps": summary.get("agent_steps_all_restarts",
                                       _times(summary.get("agent_steps"), scale)),
            "wall_seconds": summary.get("wall_seconds", summary.get("wall_seconds_this_session")),
            "cpu_seconds": summary.get("cpu_seconds")}
    if cost["env_steps"] is None:
        try:
            cfg = files.read_config(folder / "config.json")
            env = cfg.env_config()
            if cfg.evaluation == "class":
                episodes = (int(summary.get("generations", cfg.generations))
                            * cfg.episodes_per_generation_played()
                            + cfg.population * cfg.final_episodes) * cfg.restarts
                cost["env_steps"] = episodes * env.max_cycles
                cost["agent_steps"] = episodes * env.max_cycles * env.n_predators
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return {k: v for k, v in cost.items() if v is not None} or None
