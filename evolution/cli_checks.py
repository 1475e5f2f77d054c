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
from pursuit_common import options
from pursuit_env.cli_args import game_options

#: The command's own flags that never conflict with a resumed run (they do not change
#: its results); the configuration's free flags are read from its options.
RUN_FLAGS_FREE = {"resume", "eval_episodes", "no_progress", "no_gif", "snapshot_every", "help"}


def given_dests(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """The ``dest`` of every option of ``parser`` that appears in ``argv`` (abbreviations too)."""
    by_flag = {s: a.dest for a in parser._actions for s in a.option_strings}
    given = set()
    for tok in argv:
        if tok == "--":
            break
        if not tok.startswith("-") or tok == "-":
            continue
        name = tok.split("=", 1)[0]
        if name in by_flag:
            given.add(by_flag[name])
            continue
        hits = {d for f, d in by_flag.items() if f.startswith(name) and f.startswith("--")}
        if len(hits) == 1:
            given |= hits
    return given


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


def saved_value(dest: str, saved: dict[str, Any], config: type = EvolveConfig) -> Any:
    """The value flag ``dest`` stands for in a saved ``config.json`` dict (KeyError if none)."""
    table = {f.dest: f for f in options.flags(config)}
    if dest in table:
        return table[dest].saved(saved)
    if dest == "curriculum":
        return _curriculum_name(saved)
    return saved["env"][dest]


def check_paper(args: argparse.Namespace, given: set[str], preset: dict[str, Any]) -> None:
    """``--paper`` with a flag that sets one of the preset's values differently is an error."""
    if not args.paper:
        return
    for dest, value in preset.items():
        if dest in given and getattr(args, dest) != value:
            flag = "--" + dest.replace("_", "-")
            raise ValueError(f"--paper sets {flag} {value}; drop one of --paper and "
                             f"{flag} {getattr(args, dest)}")


def _free(config: type) -> set[str]:
    return {f.dest for f in options.flags(config) if f.option.resume == "free"}


def check_resume_flags(args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                       preset: dict[str, Any], config: type = EvolveConfig) -> None:
    """Every flag typed with ``--resume`` must agree with the saved run (one-line error)."""
    if "out" in given:
        raise ValueError("--out and --resume both name a folder; give only --resume DIR")
    table = {f.dest: f for f in options.flags(config)}
    for dest in sorted(given - RUN_FLAGS_FREE - _free(config)):
        if dest == "paper":
            for key, value in preset.items():
                if saved_value(key, saved, config) != value:
                    raise ValueError(f"--paper conflicts with the resumed run ({key} "
                                     f"{saved_value(key, saved, config)!r}); a resumed run "
                                     "keeps its configuration")
            continue
        try:
            have = saved_value(dest, saved, config)
        except KeyError:
            have = None
        mine = getattr(args, dest)  # as the flag spells it, like ``saved_value``
        if dest in ("grid_size",) and isinstance(have, list):
            have = have[0] if have[0] == have[1] else have
        if have != mine and not (dest not in table and have is None and mine is None):
            flag = table[dest].flag if dest in table else "--" + dest.replace("_", "-")
            raise ValueError(f"{flag} {mine!r} conflicts with the resumed run ({have!r}); a "
                             "resumed run keeps its configuration: drop the flag, or start a "
                             "new --out")


def resumed_config(args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                   config: type = EvolveConfig) -> dict:
    """The saved config dict with every typed resume-free flag (``--generations``,
    ``--checkpoint-every``) applied."""
    d = dict(saved)
    for f in options.flags(config):
        if f.option.resume == "free" and f.dest in given:
            where = d
            for key in f.path[:-1]:
                where[key] = dict(where[key])
                where = where[key]
            where[f.path[-1]] = f.typed(args)
    return d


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


def config_from_args(a: argparse.Namespace) -> EvolveConfig:
    """Build the configuration from ``pursuit evolve`` arguments: each field from its
    flag, else the method's default, else the preset's (``--paper`` or the recipe)."""
    config = _config(a)
    method = selection.registry[a.method or config.method]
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
    given = given_dests(a._parser, getattr(a, "_argv", []))
    paper = options.preset(config, "paper")
    check_paper(a, given, paper)
    if a.resume is None:
        check_method_flags(a, given)
        return config_from_args(a)
    saved = _saved_config(a.resume)
    check_resume_flags(a, given, saved, paper, config)
    return config.from_dict(resumed_config(a, given, saved, config))
