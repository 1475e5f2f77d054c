"""Parsed arguments to a config dict, by the rules the options declare: what a
typed flag may do beside ``--paper`` and under ``--resume``.

- Which flags the user actually typed (:func:`given_dests`), as opposed to
  argparse defaults: a flag typed with ``--resume`` must agree with the saved run,
  and a flag typed with ``--paper`` must not contradict the preset
  (:func:`check_paper`).
- A flag's rule under ``--resume`` is its option's ``resume``: ``"conflict"`` flags
  must equal the saved value (:func:`check_resumed`), ``"free"`` ones replace it
  (:func:`resumed`).
- :func:`from_args` applies them all: the one step from a command's parsed
  arguments to its config's values (``evolution.cli_checks.evolve_config`` for
  ``pursuit evolve``).
"""

from __future__ import annotations

import argparse
from typing import Any

from pursuit_common import options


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


def saved_value(cls: type, dest: str, saved: dict[str, Any], other: dict[str, Any]) -> Any:
    """The value flag ``dest`` stands for in saved config dict ``saved``: a flag of
    ``cls``'s, else the command's own reading ``other[dest]`` (KeyError if none)."""
    table = {f.dest: f for f in options.flags(cls)}
    return table[dest].saved(saved) if dest in table else other[dest]


def check_resumed(cls: type, args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                  other: dict[str, Any], free: set[str]) -> None:
    """Every flag typed with ``--resume`` must agree with the saved run (one-line error),
    except ``cls``'s ``resume="free"`` flags and the command's ``free`` ones; ``--paper``
    must find its preset in the saved run. ``other``: the command's own flags' saved
    values (a game's options, a curriculum's name), as :func:`saved_value` reads them."""
    if "out" in given:
        raise ValueError("--out and --resume both name a folder; give only --resume DIR")
    table = {f.dest: f for f in options.flags(cls)}
    free = free | {f.dest for f in table.values() if f.option.resume == "free"}
    for dest in sorted(given - free):
        if dest == "paper":
            for key, value in options.preset(cls, "paper").items():
                have = saved_value(cls, key, saved, other)
                if have != value:
                    raise ValueError(f"--paper conflicts with the resumed run ({key} {have!r}); "
                                     "a resumed run keeps its configuration")
            continue
        try:
            have = saved_value(cls, dest, saved, other)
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


def resumed(cls: type, args: argparse.Namespace, given: set[str], saved: dict[str, Any]
            ) -> dict[str, Any]:
    """The saved config dict with every typed ``resume="free"`` flag of ``cls`` applied."""
    d = dict(saved)
    for f in options.flags(cls):
        if f.option.resume == "free" and f.dest in given:
            where = d
            for key in f.path[:-1]:
                where[key] = dict(where[key])
                where = where[key]
            where[f.path[-1]] = f.typed(args)
    return d


def from_args(cls: type, args: argparse.Namespace, given: set[str], *,
              saved: dict[str, Any] | None = None, other: dict[str, Any] | None = None,
              free: set[str] = frozenset(), method_defaults: dict[str, Any] | None = None
              ) -> dict[str, Any]:
    """The config dict of ``cls`` that the parsed ``args`` ask for (``given``: the dests
    typed, :func:`given_dests`). ``--paper`` must not contradict its preset. A new run
    (``saved`` None): :func:`values_from_args`. A resumed run: ``saved`` with the typed
    resume-free flags applied, every other typed flag checked against it
    (:func:`check_resumed`, ``other`` and ``free`` as there)."""
    paper = bool(getattr(args, "paper", False))
    check_paper(args, given, options.preset(cls, "paper"))
    if saved is None:
        return options.values_from_args(cls, args, paper, method_defaults)
    check_resumed(cls, args, given, saved, other or {}, set(free))
    return resumed(cls, args, given, saved)
