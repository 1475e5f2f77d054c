"""One declaration per configuration field (``pursuit_common.options``).

A field declared with ``option`` gets its ``pursuit evolve`` flag and help, its
bound (on the flag and on the config), its rule under ``--resume`` and its preset
values with no edit anywhere else: the extended configs below live in this file
only, and ``pursuit evolve``'s parser, checks and resume rules built from them
take their new fields. The same system declares the game (``PursuitConfig``, whose
options are every command's game flags), the SB3 settings, the curriculum stage of
every learner, and a config of ``MarlConfig``'s shape.
"""

from __future__ import annotations

import argparse
import dataclasses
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
    a._parser, a._argv = p, argv
    read = cli_checks.parsed_args(a)
    cli_checks.check_resume_flags(a, read.given, saved, read.paper, config)
    return cli_checks.resumed_config(saved, read.typed, read.given, config)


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


# -- the same declarations beyond pursuit evolve -----------------------------------------
def test_paper_help_is_generated_and_names_every_effect():
    p = evolve_parser(EvolveConfig)
    helps = {s: a.help for a in p._actions for s in a.option_strings}
    text = helps["--paper"]
    for effect in ("--crossover-rate 0.6", "--mutation-rate 0.03", "--mutation-unit bit",
                   "--mapping ignore", "--ties lowest", "--no-bias", "--generations 5000",
                   "--episodes-per-generation 1", "--fitness-memory last", "--capture-bonus 0.0",
                   "--final-episodes 50", "--restarts 1", "--curriculum none"):
        assert effect in text, effect
    # Each effect named is what --paper gives.
    c = build(["--paper"], EvolveConfig)
    assert (c.fitness_memory, c.capture_bonus, c.final_episodes, c.stages) == ("last", 0.0, 50, ())
    assert "--blend min" in {s: a.help for a in evolve_parser()._actions
                             for s in a.option_strings}["--paper"]


def test_the_game_flags_are_pursuit_configs_declarations(capsys):
    from pursuit_env.cli_args import GAME_FLAGS, add_game_args, game_options
    from pursuit_env.config import PursuitConfig

    declared = [f.name for f in dataclasses.fields(PursuitConfig) if f.init]
    assert list(GAME_FLAGS) == declared
    p = OneLineParser(prog="pursuit eval")
    add_game_args(p)
    helps = {s: a.help for a in p._actions for s in a.option_strings}
    assert helps["--grid-size"] == "side of the torus (default 10)"
    assert helps["--max-cycles"] == "steps per episode, the life time (default 20)"
    assert game_options(p.parse_args(["--grid-size", "12", "--end-on-capture"])) == {
        "grid_size": 12, "end_on_capture": True}
    assert game_options(p.parse_args([])) == {}
    # The flag's range is the config's range: one declaration.
    low, high = options.bounds(PursuitConfig)["n_predators"]
    with pytest.raises(SystemExit):
        p.parse_args(["--n-predators", str(high + 1)])
    assert f"expected an integer in {low}..{high}" in capsys.readouterr().err
    with pytest.raises(ValueError, match=f"n_predators must be an integer <= {high}"):
        PursuitConfig(n_predators=high + 1)


def test_the_sb3_settings_are_declarations():
    from baselines.checks import DEFAULTS, SETTINGS, check_overrides

    assert DEFAULTS["ppo"] == options.defaults(SETTINGS["ppo"])
    assert DEFAULTS["ppo"]["n_worlds"] == 32 and DEFAULTS["dqn"]["buffer_size"] == 200_000
    with pytest.raises(ValueError, match=r"ppo option gamma must be a number in \[0, 1\], got 2"):
        check_overrides("ppo", {"gamma": 2})
    with pytest.raises(ValueError, match=r"dqn option train_freq must be an integer in "
                                         r"\[1, 1e\+06\], got 0"):
        check_overrides("dqn", {"train_freq": 0})
    check_overrides("ppo", {"ent_coef_end": None, "n_steps": 8})  # nullable; in range


def test_one_stage_schema_and_one_capture_bonus_bound_for_every_learner():
    from baselines.curriculum import Stage as RLStage
    from baselines.curriculum import parse_curriculum
    from evolution.curriculum import check_stages
    from pursuit_common.stages import MAX_CAPTURE_BONUS, Stage

    assert RLStage is Stage
    check_stages([{"generations": 1, "capture_bonus": MAX_CAPTURE_BONUS}])
    parse_curriculum([{"fraction": 1, "capture_bonus": MAX_CAPTURE_BONUS}])
    with pytest.raises(ValueError, match=r"stages\[0\]\.capture_bonus must be a number in"):
        check_stages([{"generations": 1, "capture_bonus": 2 * MAX_CAPTURE_BONUS}])
    with pytest.raises(ValueError, match=r"stages\[0\]\.capture_bonus must be a number in"):
        parse_curriculum([{"fraction": 1, "capture_bonus": 2 * MAX_CAPTURE_BONUS}])


@dataclass(frozen=True)
class MarlShaped:
    """A config of ``baselines.marl.MarlConfig``'s shape, declared with ``option``."""

    algo: str = option("mappo", choices=("mappo", "ippo", "qmix"))
    agent_steps: int = option(0, bound=(0, 10**12), help="0: the algorithm's default")
    n_worlds: int = option(100, bound=(1, 100_000))
    reward: str = option("team", choices=("own", "team"))
    curriculum: object = option("encircle", flag=False)
    lr: float = option(1e-3, real=(1e-12, 10.0))
    hidden: tuple = option((64, 64), flag=False)
    act: str | None = option(None, choices=("sample", "argmax"), nullable=True)
    checkpoint_seconds: float = option(60.0, real=(0.0, 1e9), resume="free")
    game: dict = option(default_factory=dict, flag=False)

    def __post_init__(self) -> None:
        options.check(self)


def test_a_marl_shaped_config_gets_flags_bounds_overrides_and_schema():
    p = OneLineParser(prog="pursuit baseline train")
    options.add_flags(p, MarlShaped)
    helps = {s: a.help for a in p._actions for s in a.option_strings}
    assert helps["--lr"] == "(default: 0.001)" and "--hidden" not in helps
    a = p.parse_args(["--lr", "0.01", "--algo", "qmix"])
    assert options.typed_values(MarlShaped, a) == {"lr": 0.01, "algo": "qmix"}
    cfg = options.with_overrides(MarlShaped(), options.typed_values(MarlShaped, a))
    assert (cfg.algo, cfg.lr, cfg.n_worlds) == ("qmix", 0.01, 100)
    # ``--set KEY=VALUE``: by name, checked by the declarations.
    assert options.with_overrides(cfg, {"act": "argmax"}).act == "argmax"
    with pytest.raises(ValueError, match=r"unknown MARL option\(s\) \['lrr'\]; allowed: "):
        options.with_overrides(cfg, {"lrr": 1}, "MARL option")
    with pytest.raises(ValueError, match=r"lr must be a number in \[1e-12, 10\], got 0"):
        options.with_overrides(cfg, {"lr": 0})
    with pytest.raises(ValueError, match=r"act must be one of \('sample', 'argmax'\), got 'x'"):
        MarlShaped(act="x")
    with pytest.raises(ValueError, match=r"n_worlds must be an integer in 1\.\.100000"):
        MarlShaped(n_worlds=0)
    # The saved config's schema, from the same fields.
    from pursuit_common import schema as S

    saved = dataclasses.asdict(cfg)
    assert S.check(saved, options.schema(MarlShaped), "config.json") == saved
    with pytest.raises(ValueError, match="config.json"):
        S.check({**saved, "algo": 3}, options.schema(MarlShaped), "config.json")
    assert [f.dest for f in options.flags(MarlShaped) if f.option.resume == "free"] == [
        "checkpoint_seconds"]
