"""``pursuit evolve``'s arguments become an :class:`EvolveConfig` here, in one function
(:func:`evolve_config`): the flags checked against each other and against a resumed run.

- Which flags the user actually typed (:func:`given_dests`), as opposed to
  argparse defaults: a flag typed with ``--resume`` must agree with the saved
  run, and a flag typed with ``--paper`` must not contradict the preset.
- A configuration flag's rule under ``--resume`` is its option's ``resume``
  (:mod:`pursuit_common.options`): ``"conflict"`` flags must equal the saved value,
  ``"free"`` ones (``--generations``, ``--checkpoint-every``) replace it
  (:func:`resumed_config`); ``--generations`` left out keeps the saved target.
- A new run's configuration is each field's flag, else the method's default, else
  the preset's (:func:`config_from_args`).
"""

from __future__ import annotations

import argparse
from typing import Any

from evolution import curriculum, selection
from evolution.config import EvolveConfig
from pursuit_common import argv, options
from pursuit_env.cli_args import game_options

#: The command's own flags that never conflict with a resumed run (they do not change
#: its results); the configuration's free flags are read from its options.
RUN_FLAGS_FREE = {"resume", "eval_episodes", "no_progress", "no_gif", "snapshot_every", "help"}


given_dests = argv.given_dests
check_paper = argv.check_paper


def _curriculum_name(saved: dict[str, Any]) -> str:
    """The name of the saved run's stages, as ``--curriculum NAME`` would make them."""
    from pursuit_common.stages import ALIASES

    def spelled(st: dict) -> dict:  # older files say "env" for "game"
        return {ALIASES.get(k, k): v for k, v in dict(st).items()}

    stages = [spelled(st) for st in saved.get("stages", [])]
    for name in curriculum.CURRICULA:
        if [spelled(st) for st in named_stages(name, saved["method"],
                                                saved["population"])] == stages:
            return name
    return "custom"


def _command_saved(saved: dict[str, Any]) -> dict[str, Any]:
    """The saved values of the command's own flags: the game's options, the curriculum's name."""
    return {**saved.get("env", {}), "curriculum": _curriculum_name(saved)}


def saved_value(dest: str, saved: dict[str, Any], config: type = EvolveConfig) -> Any:
    """The value flag ``dest`` stands for in a saved ``config.json`` dict (KeyError if none)."""
    return argv.saved_value(config, dest, saved, _command_saved(saved))


def check_resume_flags(args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                       preset: dict[str, Any], config: type = EvolveConfig) -> None:
    """Every flag typed with ``--resume`` must agree with the saved run (one-line error);
    ``preset`` is ``config``'s ``paper`` preset (read from its options)."""
    argv.check_resumed(config, args, given, saved, _command_saved(saved), RUN_FLAGS_FREE)


def resumed_config(args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                   config: type = EvolveConfig) -> dict:
    """The saved config dict with every typed resume-free flag (``--generations``,
    ``--checkpoint-every``) applied."""
    return argv.resumed(config, args, given, saved)


def named_stages(name: str, method: str, population: int) -> tuple[dict, ...]:
    """The stages ``--curriculum name`` gives a run of ``method`` and ``population``
    (each stage's generations as the method scales a default: ``default_generations``)."""
    scale = selection.registry[method].default_generations
    return tuple({**st, "generations": scale(st["generations"], population)}
                 for st in curriculum.CURRICULA[name])


def check_method_flags(a: argparse.Namespace, given: set[str]) -> None:
    """Flags the chosen method would ignore are an error (one line naming them)."""
    method = a.method or _config(a).method
    reason = selection.registry[method].ignores_operators
    if reason:
        typed = [f.flag for f in options.flags(_config(a))
                 if f.path[0] == "operators" and f.dest in given]
        if typed:
            raise ValueError(f"--method {method} does not use {', '.join(typed)} ({reason}); "
                             f"drop {'it' if len(typed) == 1 else 'them'}")


def _config(a: argparse.Namespace) -> type:
    return getattr(a, "_config", EvolveConfig)


def config_from_args(a: argparse.Namespace, values: dict[str, Any] | None = None
                     ) -> EvolveConfig:
    """Build the configuration from ``pursuit evolve`` arguments: each field from its
    flag, else the method's default, else the preset's (``--paper`` or the recipe);
    ``values``: those already read (:func:`pursuit_common.argv.from_args`)."""
    config = _config(a)
    method = selection.registry[a.method or config.method]
    if values is None:
        values = options.values_from_args(config, a, a.paper, method.command_defaults(a.paper))
    population = values["population"]
    if a.generations is None:
        values["generations"] = method.default_generations(values["generations"], population)
    recipe = "none" if a.paper else options.preset(config, "recipe").get("stages", "none")
    values["stages"] = named_stages(a.curriculum or recipe, method.name, population)
    values["env"] = game_options(a)
    return config.from_dict(values)


def _saved_config(folder: Any) -> dict[str, Any]:
    """The configuration saved in run folder ``folder`` (``config.json``, else the
    checkpoint's copy), as a dict."""
    from evolution.run import load_config

    if not any((folder / f).is_file() for f in ("config.json", "checkpoint.npz")):
        raise ValueError(f"--resume {folder}: no config.json there, nothing to resume")
    return load_config(folder).to_dict()


def evolve_config(a: argparse.Namespace) -> EvolveConfig:
    """``pursuit evolve``'s parsed arguments as the run's configuration: a new run's from
    its flags, a resumed run's saved one with the typed resume-free flags applied (every
    other typed flag must agree with it). One-line ``ValueError`` on a conflict."""
    config = _config(a)
    given = argv.given_dests(a._parser, getattr(a, "_argv", []))
    saved = _saved_config(a.resume) if a.resume is not None else None
    method = selection.registry[a.method or config.method]
    values = argv.from_args(config, a, given, saved=saved,
                               other=_command_saved(saved) if saved is not None else None,
                               free=RUN_FLAGS_FREE,
                               method_defaults=method.command_defaults(a.paper))
    if saved is not None:
        return config.from_dict(values)
    check_method_flags(a, given)
    return config_from_args(a, values)
