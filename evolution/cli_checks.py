"""``pursuit evolve`` flags checked against each other and against a resumed run.

- Which flags the user actually typed (:func:`given_dests`), as opposed to
  argparse defaults: a flag typed with ``--resume`` must agree with the saved
  run, and a flag typed with ``--paper`` must not contradict the preset.
- :func:`resumed_config`: the saved configuration, with only ``--generations``
  and ``--checkpoint-every`` allowed to change; ``--generations`` left out
  keeps the saved target.
"""

from __future__ import annotations

import argparse
from typing import Any

#: Flags that never conflict with a resumed run (they do not change its results).
RESUME_FREE = {"resume", "generations", "checkpoint_every", "eval_episodes", "no_progress",
               "no_gif", "snapshot_every", "help"}
_OPERATORS = ("crossover_rate", "mutation_rate", "mutation_unit", "crossover_points")
_NETWORK = {"descriptors": "n_descriptors", "mapping": "mapping", "activation": "activation",
            "weight_scale": "weight_scale", "ties": "ties", "bias": "bias"}
_TOP = ("method", "population", "evaluation", "episodes_per_generation", "seed", "capture_bonus",
        "final_episodes", "restarts")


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


def saved_value(dest: str, saved: dict[str, Any]) -> Any:
    """The value flag ``dest`` stands for in a saved ``config.json`` dict (KeyError if none)."""
    if dest in _TOP:
        return saved[dest]
    if dest == "curriculum":
        # The name of the saved run's stages, as ``--curriculum NAME`` would make them.
        from evolution.commands import named_stages
        from evolution.curriculum import CURRICULA
        from pursuit_env.curriculum import ALIASES

        def spelled(st: dict) -> dict:  # older files say "env" for "game"
            return {ALIASES.get(k, k): v for k, v in dict(st).items()}

        stages = [spelled(st) for st in saved.get("stages", [])]
        for name in CURRICULA:
            if [spelled(st) for st in named_stages(name, saved["method"],
                                                    saved["population"])] == stages:
                return name
        return "custom"
    if dest == "different_episodes":
        return not saved["same_episodes"]
    if dest in _OPERATORS:
        return saved["operators"][dest]
    if dest in _NETWORK:
        return saved["network"][_NETWORK[dest]]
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


def check_resume_flags(args: argparse.Namespace, given: set[str], saved: dict[str, Any],
                       preset: dict[str, Any]) -> None:
    """Every flag typed with ``--resume`` must agree with the saved run (one-line error)."""
    if "out" in given:
        raise ValueError("--out and --resume both name a folder; give only --resume DIR")
    for dest in sorted(given - RESUME_FREE):
        if dest == "paper":
            for key, value in preset.items():
                if saved_value(key, saved) != value:
                    raise ValueError(f"--paper conflicts with the resumed run ({key} "
                                     f"{saved_value(key, saved)!r}); a resumed run keeps its "
                                     "configuration")
            continue
        try:
            have = saved_value(dest, saved)
        except KeyError:
            have = None
        mine = getattr(args, dest)
        if dest in ("grid_size",) and isinstance(have, list):
            have = have[0] if have[0] == have[1] else have
        if have != mine and not (dest not in _TOP and have is None and mine is None):
            flag = "--" + dest.replace("_", "-")
            raise ValueError(f"{flag} {mine!r} conflicts with the resumed run ({have!r}); a "
                             "resumed run keeps its configuration: drop the flag, or start a "
                             "new --out")


def resumed_config(args: argparse.Namespace, given: set[str], saved: dict[str, Any]) -> dict:
    """The saved config dict with ``--generations`` / ``--checkpoint-every`` applied if typed."""
    d = dict(saved)
    for dest in ("generations", "checkpoint_every"):
        if dest in given:
            d[dest] = getattr(args, dest)
    return d
