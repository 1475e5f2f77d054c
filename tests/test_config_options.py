"""One declaration per configuration field (``pursuit_common.options``).

A field declared with ``option`` gets its ``pursuit evolve`` flag and help, its
bound (on the flag and on the config), its rule under ``--resume`` and its preset
values with no edit anywhere else: the extended configs below live in this file
only, and ``pursuit evolve``'s parser, checks and resume rules built from them
take their new fields.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest

from evolution import cli_checks, commands
from evolution.trainer import DEFAULT_RECIPE, EvolveConfig
from pursuit_common import options
from pursuit_common.cli_args import OneLineParser
from pursuit_common.options import option


@dataclass(frozen=True)
class Extended(EvolveConfig):
    """``EvolveConfig`` and three new options, each declared once."""

    pick_stream: int = option(0, bound=(0, 1000), recipe=3,
                               help="seed stream of the final pick's episodes")
    report_every: int = option(10, bound=(1, 100), resume="free")
    blend: str = option("mean", choices=("mean", "min"), paper="min")


def evolve_parser(config: type = Extended) -> argparse.ArgumentParser:
    top = OneLineParser(prog="pursuit")
    sub = top.add_subparsers()
    commands.register(sub, config)
    return sub.choices["evolve"]


def build(argv: list[str], config: type = Extended) -> EvolveConfig:
    p = evolve_parser(config)
    a = p.parse_args(argv)
    cli_checks.check_paper(a, cli_checks.given_dests(p, argv), options.preset(config, "paper"))
    return commands.config_from_args(a)


def resume(argv: list[str], saved: dict, config: type = Extended) -> dict:
    p = evolve_parser(config)
    argv = ["--resume", "r", *argv]
    a = p.parse_args(argv)
    given = cli_checks.given_dests(p, argv)
    cli_checks.check_resume_flags(a, given, saved, options.preset(config, "paper"), config)
    return cli_checks.resumed_config(a, given, saved, config)


def test_a_new_field_gets_its_flag_and_help():
    p = evolve_parser()
    helps = {s: a.help for a in p._actions for s in a.option_strings}
    assert helps["--pick-stream"] == ("seed stream of the final pick's episodes "
                                       "(default 3, 0 with --paper)")
    assert helps["--report-every"] == "(default: 10)"
    assert helps["--blend"] == "(default: mean)"
    assert "--report-every may change" in helps["--resume"]  # its resume rule, in the help
    c = build(["--pick-stream", "7", "--report-every", "5", "--blend", "min"])
    assert isinstance(c, Extended) and (c.pick_stream, c.report_every, c.blend) == (7, 5, "min")
    # Every other field is what plain ``pursuit evolve`` gives.
    plain = commands.config_from_args(evolve_parser(EvolveConfig).parse_args([])).to_dict()
    other = {k: v for k, v in c.to_dict().items()
             if k not in ("pick_stream", "report_every", "blend")}
    assert other == plain


def test_a_new_fields_presets():
    assert build([]).pick_stream == 3 and build([]).blend == "mean"  # the recipe
    assert build(["--paper"]).pick_stream == 0  # --paper: the field's default
    assert build(["--paper", "--pick-stream", "9"]).pick_stream == 9  # a default: typed wins
    assert build(["--paper"]).blend == "min"  # fixed by --paper
    assert build(["--paper", "--blend", "min"]).blend == "min"  # the same value typed again
    with pytest.raises(ValueError, match="--paper sets --blend min; drop one of --paper and "
                                         "--blend mean"):
        build(["--paper", "--blend", "mean"])
    assert options.preset(Extended, "recipe") == {**DEFAULT_RECIPE, "pick_stream": 3}


def test_a_new_fields_bound_on_the_flag_and_on_the_config(capsys):
    with pytest.raises(SystemExit) as exc:
        evolve_parser().parse_args(["--pick-stream", "1001"])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and "\n" not in err
    assert "argument --pick-stream: expected an integer in 0..1000, got '1001'" in err
    with pytest.raises(SystemExit):
        evolve_parser().parse_args(["--blend", "max"])
    assert "argument --blend: invalid choice: 'max'" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"pick_stream must be an integer in 0\.\.1000, got -1"):
        Extended(pick_stream=-1)
    with pytest.raises(ValueError, match=r"report_every must be an integer in 1\.\.100, got 1.5"):
        Extended(report_every=1.5)
    with pytest.raises(ValueError, match=r"blend must be one of \('mean', 'min'\), got 'max'"):
        Extended(blend="max")


def test_a_new_fields_resume_rule():
    saved = build(["--pick-stream", "7"]).to_dict()
    assert resume(["--pick-stream", "7"], saved) == saved  # the same value: accepted
    with pytest.raises(ValueError, match=r"--pick-stream 8 conflicts with the resumed run \(7\)"):
        resume(["--pick-stream", "8"], saved)
    # A free field's typed value replaces the saved one.
    assert resume(["--report-every", "50"], saved) == {**saved, "report_every": 50}
    assert Extended.from_dict(resume(["--report-every", "50"], saved)).report_every == 50


def _same_value_argv(f: options.Flag, value: object) -> list[str] | None:
    if f.option.negate:
        return [f.flag] if value else None
    if f.option.toggle:
        return [f.flag if value else "--no-" + f.flag[2:]]
    return [f.flag, str(value)]


@pytest.mark.parametrize("argv", [[], ["--paper"], ["--method", "cmaes"],
                                  ["--different-episodes", "--no-bias", "--seed", "5"]])
def test_every_flag_typed_again_with_its_saved_value_resumes(argv):
    """No configuration flag can be missing from the resume check: each one, typed with
    the saved run's own value, is accepted."""
    saved = commands.config_from_args(evolve_parser(EvolveConfig).parse_args(argv)).to_dict()
    flags = options.flags(EvolveConfig)
    assert {f.path[0] for f in flags} == {n for n in saved if n not in ("env", "stages")}
    for f in flags:
        typed = _same_value_argv(f, f.saved(saved))
        if typed is not None:
            resume(typed, saved, EvolveConfig)


def test_a_different_value_of_a_conflict_flag_is_refused():
    saved = commands.config_from_args(evolve_parser(EvolveConfig).parse_args([])).to_dict()
    for f in options.flags(EvolveConfig):
        value = f.saved(saved)
        if f.option.bound is not None:
            other = value + 1 if value < f.option.bound[1] else value - 1
        elif f.option.choices is not None:
            choices = f.option.allowed()
            other = next(c for c in choices if c != value)
        else:
            continue
        if f.option.resume == "free":
            assert resume([f.flag, str(other)], saved, EvolveConfig) != saved
        else:
            with pytest.raises(ValueError, match="conflicts with the resumed run"):
                resume([f.flag, str(other)], saved, EvolveConfig)
