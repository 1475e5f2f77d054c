"""Config fields that carry their own command-line flag, bound, resume rule and presets.

A field of a config dataclass declared with :func:`option` describes itself in
its metadata; from that one declaration come

- its ``pursuit evolve`` flag, with its type, choices and help (:func:`add_flags`),
- its check when the config is built, one line naming the field (:func:`check`),
- its rule under ``--resume``: ``"conflict"`` (a typed value must equal the saved
  one) or ``"free"`` (a typed value replaces the saved one) (:func:`flags`),
- its values under the named presets: ``recipe`` (what ``pursuit evolve`` runs
  with no flags; absent: the dataclass default) and ``paper`` (the value
  ``--paper`` fixes; absent: ``--paper`` uses the dataclass default, which a
  typed flag may change) (:func:`preset`, :func:`values_from_args`).

A field holding a nested config (``option(default_factory=Operators, nested=True)``)
contributes the options of that dataclass, so ``Operators`` and ``NetworkSpec``
declare their own flags beside their fields. This module knows no config of its
own: ``evolution.trainer.EvolveConfig`` is one user, and a subclass with one more
option gets its flag, check and resume rule with no other edit.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable
from dataclasses import MISSING, dataclass
from typing import Any

from pursuit_common.cli_args import int_in

#: What a typed flag may do to a resumed run.
RESUME_RULES = ("conflict", "free")
#: The presets an option may give a value under.
PRESETS = ("recipe", "paper")


class _Unset:
    """The value of a preset an option does not set."""

    def __repr__(self) -> str:
        return "UNSET"


UNSET: Any = _Unset()


@dataclass(frozen=True)
class Option:
    """The metadata :func:`option` attaches to a field (see the module docstring)."""

    flag: str | bool = True
    help: str = ""
    bound: tuple[int, int] | None = None
    choices: tuple | Callable[[], tuple] | None = None
    type: Callable[[str], Any] | None = None
    resume: str = "conflict"
    recipe: Any = UNSET
    paper: Any = UNSET
    negate: bool = False
    toggle: bool = False
    nested: bool = False

    def allowed(self) -> tuple | None:
        """The choices, read now (a function of them is called), or None."""
        return tuple(self.choices()) if callable(self.choices) else self.choices


def option(default: Any = MISSING, *, default_factory: Any = MISSING, flag: str | bool = True,
           help: str = "", bound: tuple[int, int] | None = None,  # noqa: A002 - argparse's name
           choices: tuple | Callable[[], tuple] | None = None,
           type: Callable[[str], Any] | None = None,  # noqa: A002 - argparse's name
           resume: str = "conflict", recipe: Any = UNSET, paper: Any = UNSET,
           negate: bool = False, toggle: bool = False, nested: bool = False) -> Any:
    """A dataclass field that describes its own flag, bound, resume rule and presets.

    Args:
        default, default_factory: as :func:`dataclasses.field`.
        flag: the flag (``"--descriptors"``); True: ``--`` and the field's name with
            dashes; False: no flag (the command adds one of its own, or none).
        help: the flag's help; ``{default}`` and ``{recipe}`` are filled in, and
            without them the defaults are appended.
        bound: ``(low, high)``: the field is an integer in ``low..high`` (the flag's
            type and the config's check).
        choices: the allowed values, or a function returning them (read when used).
        type: the flag's argparse type for values that are neither bounded integers
            nor choices (default: the default's type).
        resume: ``"conflict"`` or ``"free"`` (see the module docstring).
        recipe, paper: the field's value under those presets.
        negate: a bool field whose flag (``--different-episodes``) sets it False.
        toggle: a bool field with ``--flag`` / ``--no-flag``.
        nested: the field holds a config dataclass whose own options are flags too.
    """
    if resume not in RESUME_RULES:
        raise ValueError(f"resume must be one of {RESUME_RULES}, got {resume!r}")
    meta = Option(flag, help, bound, choices, type, resume, recipe, paper, negate, toggle, nested)
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={"option": meta})


def _option(f: dataclasses.Field) -> Option | None:
    return f.metadata.get("option")


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is MISSING else f.default


@dataclass(frozen=True)
class Flag:
    """One generated flag: its argparse ``dest``, spelling, field path and option."""

    dest: str
    flag: str
    path: tuple[str, ...]
    option: Option
    default: Any

    def saved(self, config: dict[str, Any]) -> Any:
        """The value this flag stands for in a saved config dict (KeyError if absent)."""
        value: Any = config
        for key in self.path:
            value = value[key]
        return (not value) if self.option.negate else value

    def typed(self, args: argparse.Namespace) -> Any:
        """The field value the parsed flag gives (None: the flag was not given)."""
        value = getattr(args, self.dest)
        if value is None:
            return None
        return (not value) if self.option.negate else value


def flags(cls: type) -> list[Flag]:
    """Every flag of config dataclass ``cls`` and its nested configs, in field order."""
    out: list[Flag] = []
    for f in dataclasses.fields(cls):
        opt = _option(f)
        if opt is None:
            continue
        if opt.nested:
            out += [dataclasses.replace(g, path=(f.name, *g.path)) for g in flags(f.default_factory)]
        elif opt.flag is not False:
            spelled = opt.flag if isinstance(opt.flag, str) else "--" + f.name.replace("_", "-")
            out.append(Flag(spelled[2:].replace("-", "_"), spelled, (f.name,), opt, _default(f)))
    return out


def _shown(value: Any) -> str:
    return str(value)


def _by_method(per_method: dict[Any, Any], recipe: Any) -> str:
    """``"20 with --method cmaes, total; 40 with --method islands"``: the methods whose own
    default differs from the recipe's, grouped by value."""
    groups: dict[str, list[str]] = {}
    for m, v in sorted(per_method.items()):
        if v != recipe:
            groups.setdefault(_shown(v), []).append(str(m))
    return "; ".join(f"{v} with --method {', '.join(ms)}" for v, ms in groups.items())


def _help(fl: Flag, per_method: dict[Any, Any]) -> str:
    opt, default = fl.option, fl.default
    recipe = default if opt.recipe is UNSET else opt.recipe
    by = _by_method(per_method, recipe)
    if "{default}" in opt.help or "{recipe}" in opt.help:
        text = opt.help.format(default=_shown(default), recipe=_shown(recipe))
        if by:
            text = f"{text} ({by})"
    elif opt.negate:
        text = opt.help
    elif by:
        text = f"{opt.help} (default {_shown(default)}; {by})".lstrip()
    elif opt.recipe is not UNSET:
        text = f"{opt.help} (default {_shown(recipe)}, {_shown(default)} with --paper)".lstrip()
    else:
        text = f"{opt.help} (default: {_shown(default)})".lstrip()
    return text.replace("%", "%%")


def add_flags(parser: argparse.ArgumentParser, cls: type,
              method_defaults: dict[str, dict[str, Any]] | None = None) -> list[Flag]:
    """Add every flag of ``cls`` to ``parser``; returns them.

    Each flag's argparse default is None, so "not given" stays visible; the
    field's value is then chosen by :func:`values_from_args`. ``method_defaults``
    maps a method name to its own defaults (field name -> value), named in the help.
    """
    method_defaults = method_defaults or {}
    added = flags(cls)
    for fl in added:
        opt = fl.option
        name = fl.path[-1]
        per_method = {m: d[name] for m, d in method_defaults.items() if len(fl.path) == 1
                      and name in d}
        kw: dict[str, Any] = {"default": None, "help": _help(fl, per_method)}
        if opt.negate:
            kw["action"] = "store_true"
        elif opt.toggle:
            kw["action"] = argparse.BooleanOptionalAction
        elif opt.bound is not None:
            kw["type"] = int_in(*opt.bound)
        elif opt.choices is not None:
            kw["choices"] = opt.allowed()
        else:
            kw["type"] = opt.type or type(fl.default)
        parser.add_argument(fl.flag, **kw)
    return added


def preset(cls: type, name: str) -> dict[str, Any]:
    """The values preset ``name`` gives, field name (top level) or flag dest (nested) -> value."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {name!r}")
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        opt = _option(f)
        if opt is not None and not opt.nested and getattr(opt, name) is not UNSET:
            out[f.name] = getattr(opt, name)
    for fl in flags(cls):
        if len(fl.path) > 1 and getattr(fl.option, name) is not UNSET:
            out[fl.dest] = getattr(fl.option, name)
    return out


def values_from_args(cls: type, args: argparse.Namespace, paper: bool,
                     method_defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """The field values the parsed flags of ``cls`` give, nested configs as dicts.

    A flag's value is, in order: the ``paper`` preset's value under ``--paper``;
    the typed value; the method's own default (``method_defaults``, top-level
    fields); without ``--paper`` the ``recipe`` preset's value; the field's default.
    Fields without a flag are left out (the caller fills them in).
    """
    method_defaults = method_defaults or {}
    out: dict[str, Any] = {}
    for fl in flags(cls):
        opt, typed = fl.option, fl.typed(args)
        if paper and opt.paper is not UNSET:
            value = opt.paper
        elif typed is not None:
            value = typed
        elif len(fl.path) == 1 and fl.path[0] in method_defaults:
            value = method_defaults[fl.path[0]]
        elif not paper and opt.recipe is not UNSET:
            value = opt.recipe
        else:
            value = fl.default
        where = out
        for key in fl.path[:-1]:
            where = where.setdefault(key, {})
        where[fl.path[-1]] = value
    return out


def check(config: Any) -> None:
    """The bounds and choices the options of ``config``'s own fields declare; a ValueError
    naming the first field out of them."""
    for f in dataclasses.fields(config):
        opt = _option(f)
        if opt is None:
            continue
        v = getattr(config, f.name)
        if opt.bound is not None:
            low, high = opt.bound
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ValueError(f"{f.name} must be an integer in {low}..{high}, got {v!r}")
        choices = opt.allowed()
        if choices is not None and v not in choices:
            raise ValueError(f"{f.name} must be one of {choices}, got {v!r}")
