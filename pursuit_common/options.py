"""The one declarative config system: dataclass fields that carry their own
command-line flag, bound, resume rule and presets.

A field of a config dataclass declared with :func:`option` describes itself in
its metadata; from that one declaration come

- its flag, with its type, choices and help (:func:`add_flags`), and the values
  typed (:func:`typed_values`, :func:`values_from_args`),
- its check when the config is built, one line naming the field (:func:`check`;
  a config with messages of its own reads the ranges with :func:`bounds`),
- its rule under ``--resume``: ``"conflict"`` (a typed value must equal the saved
  one) or ``"free"`` (a typed value replaces the saved one) (:func:`flags`),
- its values under the named presets: ``recipe`` (what ``pursuit evolve`` runs
  with no flags; absent: the dataclass default) and ``paper`` (the value
  ``--paper`` fixes; absent: ``--paper`` uses the dataclass default, which a
  typed flag may change) (:func:`preset`, :func:`values_from_args`).

A field holding a nested config (``option(default_factory=Operators, nested=True)``)
contributes the options of that dataclass, so ``Operators`` and ``NetworkSpec``
declare their own flags beside their fields. This module knows no config of its
own; its users are ``pursuit_env.config.PursuitConfig`` (every command's game
flags), ``evolution.trainer.EvolveConfig`` (``pursuit evolve``), the SB3 settings
(``baselines.checks``) and the curriculum stage (``pursuit_common.stages``). A
subclass with one more option gets its flag, check and resume rule with no other
edit.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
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
    real: tuple[float, float] | None = None
    switch: bool = False
    nullable: bool = False
    spelled: str = ""

    def allowed(self) -> tuple | None:
        """The choices, read now (a function of them is called), or None."""
        return tuple(self.choices()) if callable(self.choices) else self.choices


def option(default: Any = MISSING, *, default_factory: Any = MISSING, flag: str | bool = True,
           help: str = "", bound: tuple[int, int] | None = None,  # noqa: A002 - argparse's name
           choices: tuple | Callable[[], tuple] | None = None,
           type: Callable[[str], Any] | None = None,  # noqa: A002 - argparse's name
           resume: str = "conflict", recipe: Any = UNSET, paper: Any = UNSET,
           negate: bool = False, toggle: bool = False, nested: bool = False,
           real: tuple[float, float] | None = None, switch: bool = False,
           nullable: bool = False, spelled: str = "") -> Any:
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
        real: ``(low, high)``: the field is a finite real number in ``low..high``.
        switch: a bool field whose flag (``--end-on-capture``) sets it True.
        nullable: ``None`` is allowed besides the bound (``--set KEY=null``).
        spelled: a field without a flag of its own: the command's flag that sets it
            (``--curriculum`` for ``stages``), as :func:`preset_help` names it.
    """
    if resume not in RESUME_RULES:
        raise ValueError(f"resume must be one of {RESUME_RULES}, got {resume!r}")
    meta = Option(flag, help, bound, choices, type, resume, recipe, paper, negate, toggle, nested,
                  real, switch, nullable, spelled)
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
        value = getattr(args, self.dest, None)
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


def _help(fl: Flag, per_method: dict[Any, Any], append: bool) -> str:
    opt, default = fl.option, fl.default
    recipe = default if opt.recipe is UNSET else opt.recipe
    by = _by_method(per_method, recipe)
    if not append and "{" not in opt.help:
        text = opt.help
    elif "{default}" in opt.help or "{recipe}" in opt.help:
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


def add_flags(parser: argparse.ArgumentParser | argparse._ArgumentGroup, cls: type,
              method_defaults: dict[str, dict[str, Any]] | None = None,
              append_defaults: bool = True) -> list[Flag]:
    """Add every flag of ``cls`` to ``parser`` (or an argument group); returns them.

    Each flag's argparse default is None, so "not given" stays visible; the
    field's value is then chosen by :func:`values_from_args` (or
    :func:`typed_values`). ``method_defaults`` maps a method name to its own
    defaults (field name -> value), named in the help. ``append_defaults=False``:
    a help without ``{default}`` is shown as written (it states its default itself).
    """
    method_defaults = method_defaults or {}
    added = flags(cls)
    for fl in added:
        opt = fl.option
        name = fl.path[-1]
        per_method = {m: d[name] for m, d in method_defaults.items() if len(fl.path) == 1
                      and name in d}
        kw: dict[str, Any] = {"default": None, "help": _help(fl, per_method, append_defaults)}
        if opt.negate or opt.switch:
            kw["action"] = "store_true"
        elif opt.toggle:
            kw["action"] = argparse.BooleanOptionalAction
        elif opt.bound is not None:
            kw["type"] = int_in(*opt.bound)
        elif opt.choices is not None:
            kw["choices"] = opt.allowed()
        elif opt.real is not None:
            kw["type"] = opt.type or float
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


def typed_values(cls: type, args: argparse.Namespace) -> dict[str, Any]:
    """The field values of ``cls`` (top level) whose flags were given (unset ones left out)."""
    return {fl.path[0]: fl.typed(args) for fl in flags(cls)
            if len(fl.path) == 1 and fl.typed(args) is not None}


def bounds(cls: type) -> dict[str, tuple[Any, Any]]:
    """Field name -> the ``(low, high)`` its option declares (``bound`` or ``real``)."""
    out = {}
    for f in dataclasses.fields(cls):
        opt = _option(f)
        if opt is not None and (opt.bound or opt.real) is not None:
            out[f.name] = opt.bound if opt.bound is not None else opt.real
    return out


def defaults(cls: type) -> dict[str, Any]:
    """Field name -> default of every field of ``cls``, in field order (fresh copies)."""
    return {f.name: _default(f) for f in dataclasses.fields(cls) if f.init}


def preset_help(cls: type, name: str = "paper") -> str:
    """What preset ``name`` does, generated from the options: the values it fixes
    (``--mapping ignore``), then the defaults it restores where a flag is not typed
    (every option with a ``recipe`` value of its own)."""
    fixed, restored = [], []
    for fl in flags(cls) + [_flagless(f) for f in dataclasses.fields(cls)
                            if (o := _option(f)) is not None and o.spelled]:
        opt = fl.option
        if getattr(opt, name) is not UNSET:
            fixed.append(_spell(fl, getattr(opt, name)))
        elif name == "paper" and opt.recipe is not UNSET:
            restored.append(_spell(fl, fl.default))
    text = ", ".join(fixed)
    if restored:
        text += f"; where not typed: {', '.join(restored)}"
    return text.replace("%", "%%")


def _flagless(f: dataclasses.Field) -> Flag:
    opt = f.metadata["option"]
    return Flag(f.name, opt.spelled, (f.name,), opt, _default(f))


def _spell(fl: Flag, value: Any) -> str:
    if fl.option.toggle and isinstance(value, bool):
        return fl.flag if value else "--no-" + fl.flag[2:]
    if fl.option.spelled and value in ((), None):
        return f"{fl.flag} none"
    return f"{fl.flag} {_shown(value)}"


def schema(cls: type, special: dict[str, Any] | None = None) -> Any:
    """The saved form of config dataclass ``cls`` (``config.json``) as a
    :mod:`pursuit_common.schema` spec, read from its fields: a nested config is an
    object of its fields, a dict field an object, a bool field ``true``/``false``, a
    text field a string; ``special`` gives a field's spec outright (``stages``). The
    ranges stay the config's own check, run when the dict is built into a config."""
    from pursuit_common import schema as S

    special = special or {}
    spec: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        opt, default = _option(f), _default(f)
        if f.name in special:
            spec[f.name] = special[f.name]
        elif opt is not None and opt.nested:
            spec[f.name] = S.Obj({g.name: S.Any_() for g in dataclasses.fields(default)})
        elif isinstance(default, dict):
            spec[f.name] = S.Obj({}, extra=S.Any_())
        elif isinstance(default, bool):
            spec[f.name] = S.Bool()
        elif isinstance(default, str):
            spec[f.name] = S.Str()
        else:
            spec[f.name] = S.Any_()
    return S.Obj(spec)


def with_overrides(config: Any, overrides: dict[str, Any], what: str = "option") -> Any:
    """``config`` with ``overrides`` (field name -> value, e.g. from ``--set KEY=VALUE``)
    applied and checked again; an unknown name is refused with the allowed ones."""
    known = [f.name for f in dataclasses.fields(config) if f.init]
    bad = sorted(set(overrides) - set(known))
    if bad:
        raise ValueError(f"unknown {what}(s) {bad}; allowed: {sorted(known)}")
    return dataclasses.replace(config, **overrides)


def _real_ok(v: Any, low: float, high: float) -> bool:
    return (not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
            and low <= v <= high)


def check(config: Any) -> None:
    """The bounds and choices the options of ``config``'s own fields declare; a ValueError
    naming the first field out of them."""
    for f in dataclasses.fields(config):
        opt = _option(f)
        if opt is None:
            continue
        v = getattr(config, f.name)
        if v is None and opt.nullable:
            continue
        if opt.real is not None and not _real_ok(v, *opt.real):
            low, high = opt.real
            raise ValueError(f"{f.name} must be a number in [{low:g}, {high:g}], got {v!r}")
        if opt.bound is not None:
            low, high = opt.bound
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ValueError(f"{f.name} must be an integer in {low}..{high}, got {v!r}")
        choices = opt.allowed()
        if choices is not None and v not in choices:
            raise ValueError(f"{f.name} must be one of {choices}, got {v!r}")
