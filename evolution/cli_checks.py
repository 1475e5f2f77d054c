"""``pursuit evolve``'s parsed arguments become an :class:`EvolveConfig` here, in one
function (:func:`evolve_config`), by the rules the config's options declare
(:mod:`pursuit_common.options`).

- Which flags the user actually typed (:func:`given_dests`), as opposed to argparse
  defaults: a flag typed with ``--paper`` must not contradict the preset
  (:func:`check_paper`), and a flag typed with ``--resume`` must agree with the saved
  run (:func:`check_resume_flags`).
- A configuration flag's rule under ``--resume`` is its option's ``resume``:
  ``"conflict"`` flags must equal the saved value, ``"free"`` ones (``--generations``,
  ``--checkpoint-every``) replace it (:func:`resumed_config`); ``--generations`` left
  out keeps the saved target. The saved run is read once, checked, by
  :func:`evolution.files.saved_config`.
- A new run's configuration is each field's flag, else the method's default, else
  the preset's (:func:`config_from_args`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

from evolution import curriculum, files, selection
from evolution.config import EvolveConfig
from pursuit_common import options
from pursuit_common.stages import ALIASES
from pursuit_env.cli_args import game_options

#: The command's own flags that never conflict with a resumed run (they do not change
#: its results); the configuration's free flags are read from its options.
RUN_FLAGS_FREE = {"resume", "eval_episodes", "no_progress", "no_gif", "snapshot_every", "help"}


@dataclass(frozen=True)
class ParsedArgs:
    """What ``pursuit evolve``'s parsed arguments say, read once by the options' rules.

    Attributes:
        config: the config dataclass (:class:`EvolveConfig`, or an extension of it).
        given: the ``dest`` of every flag typed (:func:`given_dests`).
        typed: each configuration flag's field value (``None``: not typed), by ``dest``.
        values: a new run's field values: each flag, else the method's default, else
            the preset's (``pursuit_common.options.values_from_args``).
        paper, recipe: the two presets' values.
        game: the game's typed options (``pursuit_env.cli_args.game_options``).
    """

    config: type
    given: frozenset[str]
    typed: dict[str, Any]
    values: dict[str, Any]
    paper: dict[str, Any]
    recipe: dict[str, Any]
    game: dict[str, Any]


def parsed_args(a: argparse.Namespace) -> ParsedArgs:
    """:class:`ParsedArgs` of ``pursuit evolve``'s parsed arguments ``a``."""
    config = _config(a)
    method = selection.registry[a.method or config.method]
    return ParsedArgs(config, frozenset(given_dests(a._parser, getattr(a, "_argv", []))),
                      {f.dest: f.typed(a) for f in options.flags(config)},
                      options.values_from_args(config, a, a.paper, method.command_defaults(a.paper)),
                      options.preset(config, "paper"), options.preset(config, "recipe"),
                      game_options(a))


def evolve_config(a: argparse.Namespace) -> EvolveConfig:
    """``pursuit evolve``'s parsed arguments as the run's configuration: a new run's from
    its flags, a resumed run's saved one with the typed resume-free flags applied (every
    other typed flag must agree with it). One-line ``ValueError`` on a conflict."""
    read = parsed_args(a)
    saved = files.saved_config(a.resume).to_dict() if a.resume is not None else None
    check_paper(a, read.given, read.paper)
    if saved is not None:
        check_resume_flags(a, read.given, saved, read.paper, read.config)
        return read.config.from_dict(resumed_config(saved, read.typed, read.given, read.config))
    check_method_flags(a, read.given)
    return config_from_args(a, read)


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


def check_paper(args: argparse.Namespace, given: set[str], preset: dict[str, Any]) -> None:
    """``--paper`` with a flag that sets one of the preset's values differently is an error."""
    if not getattr(args, "paper", False):
        return
    for dest, value in preset.items():
        if dest in given and getattr(args, dest) != value:
            flag = "--" + dest.replace("_", "-")
            raise ValueError(f"--paper sets {flag} {value}; drop one of --paper and "
                             f"{flag} {getattr(args, dest)}")


def _curriculum_name(saved: dict[str, Any]) -> str:
    """The name of the saved run's stages, as ``--curriculum NAME`` would make them."""

    def spelled(st: dict) -> dict:  # older files say "env" for "game"
        return {ALIASES.get(k, k): v for k, v in dict(st).items()}

    stages = [spelled(st) for st in saved.get("stages", [])]
    for name in curriculum.CURRICULA:
        if [spelled(st) for st in named_stages(name, saved["method"],
                                                saved["population"])] == stages:
            return name
    return "custom"


def saved_value(dest: str, saved: dict[str, Any], config: type = EvolveConfig) -> Any:
    """The value flag ``dest`` stands for in a saved ``config.json`` dict (KeyError if
    none): a configuration flag's, else the command's own (the game's options, the
    curriculum's name)."""
    table = {f.dest: f for f in options.flags(config)}
    if dest in table:
        return table[dest].saved(saved)
    if dest == "curriculum":
        return _curriculum_name(saved)
    return saved.get("env", {})[dest]


def check_resume_flags(args: argparse.Namespace, given: set[str] | frozenset[str],
                       saved: dict[str, Any], preset: dict[str, Any],
                       config: type = EvolveConfig) -> None:
    """Every flag typed with ``--resume`` must agree with the saved run (one-line error),
    except the configuration's ``resume="free"`` flags and :data:`RUN_FLAGS_FREE`;
    ``--paper`` must find ``preset`` (``config``'s ``paper`` preset) in the saved run."""
    if "out" in given:
        raise ValueError("--out and --resume both name a folder; give only --resume DIR")
    table = {f.dest: f for f in options.flags(config)}
    free = RUN_FLAGS_FREE | {f.dest for f in table.values() if f.option.resume == "free"}
    for dest in sorted(given - free):
        if dest == "paper":
            for key, value in preset.items():
                have = saved_value(key, saved, config)
                if have != value:
                    raise ValueError(f"--paper conflicts with the resumed run ({key} {have!r}); "
                                     "a resumed run keeps its configuration")
            continue
        try:
            have = saved_value(dest, saved, config)
        except KeyError:
            have = None
        mine = getattr(args, dest)  # as the flag spells it, like ``saved_value``
        if dest == "grid_size" and isinstance(have, list):
            have = have[0] if have[0] == have[1] else have
        if have != mine and not (dest not in table and have is None and mine is None):
            flag = table[dest].flag if dest in table else "--" + dest.replace("_", "-")
            raise ValueError(f"{flag} {mine!r} conflicts with the resumed run ({have!r}); a "
                             "resumed run keeps its configuration: drop the flag, or start a "
                             "new --out")


def resumed_config(saved: dict[str, Any], typed: dict[str, Any],
                   given: set[str] | frozenset[str], config: type = EvolveConfig) -> dict:
    """The saved config dict with every typed resume-free flag (``--generations``,
    ``--checkpoint-every``) applied; ``typed``: the flags' values (:class:`ParsedArgs`)."""
    d = dict(saved)
    for f in options.flags(config):
        if f.option.resume == "free" and f.dest in given:
            where = d
            for key in f.path[:-1]:
                where[key] = dict(where[key])
                where = where[key]
            where[f.path[-1]] = typed[f.dest]
    return d


def named_stages(name: str, method: str, population: int) -> tuple[dict, ...]:
    """The stages ``--curriculum name`` gives a run of ``method`` and ``population``
    (each stage's generations as the method scales a default: ``default_generations``)."""
    scale = selection.registry[method].default_generations
    return tuple({**st, "generations": scale(st["generations"], population)}
                 for st in curriculum.CURRICULA[name])


def check_method_flags(a: argparse.Namespace, given: set[str] | frozenset[str]) -> None:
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


def config_from_args(a: argparse.Namespace, read: ParsedArgs | None = None) -> EvolveConfig:
    """Build a new run's configuration from ``pursuit evolve`` arguments: each field from
    its flag, else the method's default, else the preset's (``--paper`` or the recipe);
    ``read``: the arguments as :func:`parsed_args` reads them (read here if None)."""
    read = read or parsed_args(a)
    method = selection.registry[a.method or read.config.method]
    values = dict(read.values)
    population = values["population"]
    recipe = "none" if a.paper else read.recipe.get("stages", "none")
    values["stages"] = named_stages(a.curriculum or recipe, method.name, population)
    values["env"] = read.game
    if a.generations is None:
        values["generations"] = method.default_generations(values["generations"], population)
    return read.config.from_dict(values)
