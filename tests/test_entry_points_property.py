"""Property: no input through the CLI or the API crashes or prints a traceback.

Each CLI rejection is one line on stderr with exit code 2; each API rejection
is a ValueError naming the field. Values are drawn from hostile ranges (huge,
negative, fractional, non-numeric, overflowing) for the flags that size work.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from evolution.run import evolve as real_evolve  # before ``no_run`` replaces it
from pursuit.cli import main
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit

HOSTILE_NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from(["1e9", "1e12", "-0", "0", "1", "2", "9223372036854775808", "nan", "inf",
                     "-inf", "1.5", "", "x", "0x10", "1e39", "-1e39", "3", "16"]),
    st.floats(allow_nan=True, allow_infinity=True),
).map(str)

EVOLVE_FLAGS = ["--grid-size", "--population", "--episodes-per-generation", "--seed",
                "--generations", "--eval-episodes", "--final-episodes", "--n-predators",
                "--n-prey", "--sensor-range", "--max-cycles", "--reward-adjacent",
                "--reward-eat", "--mutation-rate", "--crossover-rate", "--descriptors",
                "--weight-scale", "--capture-bonus", "--checkpoint-every"]
EVAL_FLAGS = ["--episodes", "--seed", "--grid-size", "--n-predators", "--sensor-range",
              "--max-cycles", "--reward-eat"]


def run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse's own errors exit through SystemExit
            rc = e.code
    return int(rc), err.getvalue()


def assert_clean(rc: int, err: str) -> None:
    assert "Traceback" not in err, err
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1, err


class Accepted(ValueError):
    """Raised by the stand-in for the run itself: the command got past every check."""


def _whole(text: str) -> int | None:
    """The integer an integer flag reads from ``text`` (``1e6``-style whole numbers too)."""
    try:
        return int(text)
    except ValueError:
        try:
            f = float(text)
        except (ValueError, OverflowError):
            return None
        return int(f) if f.is_integer() else None


def _real(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


# Each flag's own documented range (the help and docs/evolution.md), written out here
# rather than read from the code under test: a value outside it must be refused by the
# flag itself ("argument --flag: ..."), before any configuration is built.
INT_RANGES = {"--grid-size": (1, 1000), "--population": (2, 100_000),
              "--episodes-per-generation": (1, 10**7), "--seed": (0, 2**62),
              "--generations": (0, 10**8), "--eval-episodes": (1, 10**7),
              "--final-episodes": (1, 10**7), "--n-predators": (1, 10_000),
              "--n-prey": (0, 10_000), "--sensor-range": (1, 1000), "--max-cycles": (1, 10**6),
              "--descriptors": (1, 100_000), "--checkpoint-every": (0, 10**8)}
RATE_FLAGS = ("--mutation-rate", "--crossover-rate")
REAL_FLAGS = ("--reward-adjacent", "--reward-eat", "--weight-scale", "--capture-bonus")


def _torus(p: int) -> bool:
    """The default method's population forms a torus of at least 4 x 4 (its most square
    factorisation)."""
    rows = max(d for d in range(1, math.isqrt(p) + 1) if p % d == 0)
    return rows >= 4


def expected(flag: str, text: str) -> str:
    """What ``pursuit evolve FLAG=text`` (every other flag at its default) must do:
    ``"flag"`` (refused by the flag's own check), ``"refuse"`` (refused by a later
    check: a game that does not fit, work that does not fit the bounds), ``"accept"``."""
    if flag in INT_RANGES:
        v = _whole(text)
        lo, hi = INT_RANGES[flag]
        if v is None or not lo <= v <= hi:
            return "flag"
        # The game must fit on the grid: the default game is 20 predators and a prey
        # with sensor range 2 on a 10 x 10 grid.
        if flag == "--grid-size" and (v < 5 or v * v < 21):
            return "refuse"
        # The final pick's tables: 2 restarts x 20 genomes x 500 episodes x a world's bytes
        # (the grid's cells and about 580 bytes of robots) must fit in 4 GiB.
        if flag == "--grid-size" and 2 * 20 * 500 * (v * v + 580) > 4 * 2**30:
            return "refuse"
        if flag == "--population" and (2 * v * 500 * 680 > 4 * 2**30 or not _torus(v)):
            return "refuse"
        if flag == "--sensor-range" and 10 < 2 * v + 1:
            return "refuse"
        if flag in ("--n-predators", "--n-prey") and v + (1 if flag == "--n-predators" else 20) > 100:
            return "refuse"
        if flag == "--descriptors" and v < 2:
            return "refuse"
        # Work per generation (2 restarts, a 16-genome tournament, 20 episodes a genome,
        # 20 cycles, 21 robots and prey; a 10-episode curriculum stage) and the episode
        # tables (2 restarts x 20 genomes x episodes x about 680 bytes a world) bound.
        if flag == "--episodes-per-generation" and (2 * 16 * v * 20 * 21 > 10**9
                                                    or 2 * 20 * v * 680 > 4 * 2**30):
            return "refuse"
        if flag == "--max-cycles" and 2 * 16 * 20 * v * 21 > 10**9:
            return "refuse"
        if flag == "--final-episodes" and 2 * 20 * v * 680 > 4 * 2**30:
            return "refuse"
        return "accept"
    v = _real(text)
    if flag in RATE_FLAGS:
        return "accept" if v is not None and 0.0 <= v <= 1.0 else "flag"
    if v is None:
        return "flag"
    if v != v or abs(v) == float("inf"):
        return "refuse"
    if flag == "--weight-scale":
        return "accept" if 0 < v < 1e6 else "refuse"
    if flag == "--capture-bonus":
        return "accept" if 0 <= v < 1e6 else "refuse"
    return "accept" if abs(v) <= 1e6 else "refuse"


MUTANT_CATCHERS = [("--episodes-per-generation", "5000000"), ("--final-episodes", "9000000"),
                   ("--max-cycles", "1000000"), ("--mutation-rate", "2"),
                   ("--crossover-rate", "-0.5"), ("--grid-size", "3"), ("--n-predators", "100"),
                   ("--grid-size", "5000"), ("--seed", "-1"), ("--seed", "0"),
                   ("--mutation-rate", "1"), ("--grid-size", "1000")]


def check_evolve_flag(flag: str, value: str, root) -> None:  # noqa: ANN001
    out = root / "fresh"
    rc, err = run_cli(["evolve", "--out", str(out), "--no-gif", "--no-progress",
                       f"{flag}={value}"])
    assert "Traceback" not in err, err
    assert rc == 2, (rc, err)
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert not out.exists(), "nothing may be written before the run itself"
    want = expected(flag, value)
    got = "accept" if "ACCEPTED" in err else "refuse"
    assert got == ("accept" if want == "accept" else "refuse"), (flag, value, want, err)
    if want == "flag":  # refused by the flag itself, naming it
        assert f"argument {flag}" in err, (flag, value, err)


@pytest.fixture
def no_run(monkeypatch):
    """The run itself replaced by a stand-in that raises :class:`Accepted` (no work)."""
    import evolution.run

    def accepted(*args, **kwargs):
        raise Accepted("ACCEPTED")

    monkeypatch.setattr(evolution.run, "evolve", accepted)
    monkeypatch.setattr(evolution.run, "_evolve", accepted)


@pytest.mark.parametrize("flag,value", MUTANT_CATCHERS)
def test_evolve_flags_hand_picked(tmp_path, no_run, flag, value):
    """Values at the bounds each check enforces (a removed or loosened bound turns one red)."""
    check_evolve_flag(flag, value, tmp_path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flag=st.sampled_from(EVOLVE_FLAGS), value=HOSTILE_NUMBERS)
def test_evolve_flags_never_crash(tmp_path, no_run, flag, value):
    """Accepted exactly when the documented ranges and bounds allow it: a refusal is one
    line with exit code 2 and nothing written; an accepted command reaches the run."""
    check_evolve_flag(flag, value, tmp_path)


@settings(max_examples=25, deadline=None)
@given(flag=st.sampled_from(EVAL_FLAGS), value=HOSTILE_NUMBERS)
def test_eval_flags_never_crash(flag, value):
    # --episodes bounded low so an accepted value does little work
    argv = ["eval", "random", f"{flag}={value}"]
    if flag != "--episodes":
        argv += ["--episodes", "2"]
    try:
        big = float(value) > 1000
    except ValueError:
        big = False
    if big and flag in ("--episodes", "--max-cycles"):
        return  # a valid large count would only be slow, not wrong
    rc, err = run_cli(argv)
    assert_clean(rc, err)


FIELDS = ["grid_size", "n_predators", "n_prey", "sensor_range", "prey_sensor_range", "max_cycles",
          "move_order", "observation", "reward_adjacent", "reward_eat", "end_on_capture",
          "prey_ties"]
ANY_VALUE = st.one_of(st.integers(min_value=-(2**70), max_value=2**70), st.floats(),
                      st.text(max_size=5), st.booleans(), st.none(),
                      st.lists(st.integers(-5, 2000), max_size=3))


@settings(max_examples=150, deadline=None)
@given(field=st.sampled_from(FIELDS + ["bogus_option"]), value=ANY_VALUE)
@example(field="grid_size", value=5000)
@example(field="grid_size", value=3)
@example(field="n_predators", value=100)
def test_config_accepts_or_names_the_field(field, value):
    try:
        cfg = PursuitConfig(**{field: value})
    except ValueError as exc:
        assert field in str(exc), str(exc)
    else:  # accepted: within the documented bounds, and the game fits its grid
        h, w = cfg.shape
        assert 1 <= h <= 1000 and 1 <= w <= 1000, cfg.grid_size
        assert cfg.n_predators + cfg.n_prey <= h * w
        assert min(h, w) >= 2 * max(cfg.sensor_range, cfg.prey_sensor_range) + 1
        assert 1 <= cfg.max_cycles <= 10**6 and 1 <= cfg.n_predators <= 10_000


@settings(max_examples=60, deadline=None)
@given(seed=st.one_of(st.integers(min_value=-(2**70), max_value=2**70), st.floats(),
                      st.booleans(), st.text(max_size=3)),
       n_worlds=st.one_of(st.integers(-3, 4), st.floats(), st.none()))
def test_reset_accepts_or_names_the_field(seed, n_worlds):
    core = BatchedPursuit()
    try:
        state = core.reset(seed=seed, n_worlds=n_worlds)
    except ValueError as exc:
        assert "seed" in str(exc) or "n_worlds" in str(exc), str(exc)
    else:
        assert 0 <= seed < 2**63 and state.n_worlds == n_worlds


@settings(max_examples=60, deadline=None)
@given(field=st.sampled_from(["predators", "prey", "grid", "t", "rng", "encircled"]),
       how=st.sampled_from(["dtype", "shape", "value", "noncontig"]), value=st.integers(-50, 50))
def test_mangled_states_are_refused_before_the_kernels(field, how, value):
    core = BatchedPursuit()
    state = core.reset(seed=1, n_worlds=2)
    arr = getattr(state, field)
    if how == "dtype":
        new = arr.astype(np.float32 if arr.dtype != np.float32 else np.int64)
    elif how == "shape":
        new = np.concatenate([arr, arr[:1]])
    elif how == "noncontig":
        new = np.repeat(arr, 2, axis=-1)[..., ::2] if arr.ndim > 1 else np.repeat(arr, 2)[::2]
    else:
        new = arr.copy()
        new.reshape(-1)[0] = abs(value) if new.dtype == np.uint64 else value
    setattr(state, field, new)
    try:
        core.step(state, np.zeros((2, 20), np.int64))
        core.observe(state)
    except ValueError as exc:
        assert "state" in str(exc), str(exc)


def test_a_couple_of_subprocess_runs_print_no_traceback(tmp_path):
    import subprocess
    import sys

    for argv in (["evolve", "--seed", "9223372036854775808"],
                 ["eval", str(tmp_path / "missing.npz")]):
        p = subprocess.run([sys.executable, "-m", "pursuit.cli", *argv], capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr



EVOLVE_FIELDS = ["population", "generations", "seed", "episodes_per_generation", "final_episodes",
                 "checkpoint_every", "capture_bonus", "eval_episodes"]
FIELD_RANGES = {"population": (2, 100_000), "generations": (0, 10**8), "seed": (0, 2**62),
                "episodes_per_generation": (1, 10**7), "final_episodes": (1, 10**7),
                "checkpoint_every": (0, 10**8), "eval_episodes": (1, 10**7)}


def api_expected(field: str, value) -> bool:  # noqa: ANN001
    """Whether ``EvolveConfig(field=value)`` (paper defaults otherwise) must be accepted."""
    if field == "capture_bonus":
        return (not isinstance(value, bool) and isinstance(value, int | float)
                and 0 <= value < 1e6)
    if isinstance(value, bool) or not isinstance(value, int):
        return False
    lo, hi = FIELD_RANGES[field]
    if not lo <= value <= hi:
        return False
    # One run, population 20 (a tournament evaluates 16), 1 episode, 20 cycles, 21 agents.
    if field == "episodes_per_generation" and (16 * value * 20 * 21 > 10**9
                                               or 20 * value * 680 > 4 * 2**30):
        return False
    if field == "final_episodes" and 20 * value * 680 > 4 * 2**30:
        return False
    if field == "population" and (value * 680 * 50 > 4 * 2**30 or not _torus(value)):
        return False
    return True


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(EVOLVE_FIELDS),
       value=st.one_of(st.integers(min_value=-(2**70), max_value=2**70), st.floats(),
                       st.booleans(), st.none()))
def test_evolve_api_rejects_by_field_before_any_work(tmp_path, no_run, field, value):
    """``evolve(EvolveConfig(...))``: a bad size is a ValueError naming it, before the folder
    is touched; an accepted one reaches the run (the stand-in), and the folder it claimed
    is gone again."""
    from evolution.trainer import EvolveConfig

    out = tmp_path / "fresh"
    try:
        kw = {} if field == "eval_episodes" else {field: value}
        config = EvolveConfig(**kw)  # the config checks its own bounds when built
        real_evolve(config, out, progress=False, gif=False,
                    eval_episodes=value if field == "eval_episodes" else 1)
    except Accepted:
        assert api_expected(field, value), (field, value)
    except ValueError as exc:
        assert field in str(exc), str(exc)
        assert not api_expected(field, value), (field, value, str(exc))
    assert not out.exists()


# -- each input check has a property that goes red without it ---------------------------
@settings(max_examples=200, deadline=None)
@given(grid=st.integers(1, 12), sensor=st.integers(1, 6), prey_sensor=st.integers(1, 6),
       n_predators=st.integers(1, 150), n_prey=st.integers(0, 12))
@example(grid=4, sensor=2, prey_sensor=1, n_predators=1, n_prey=1)
@example(grid=10, sensor=2, prey_sensor=5, n_predators=1, n_prey=1)
@example(grid=5, sensor=2, prey_sensor=2, n_predators=25, n_prey=1)
def test_the_game_fits_its_grid_or_is_refused(grid, sensor, prey_sensor, n_predators, n_prey):
    """Grid consistency: every sensor fits the grid (a side of at least 2 x range + 1) and
    every agent has a cell; a game that breaks either is refused naming grid_size or
    n_predators + n_prey. The small ranges sit on the boundaries."""
    fits = grid >= 2 * max(sensor, prey_sensor) + 1
    room = n_predators + n_prey <= grid * grid
    try:
        PursuitConfig(grid_size=grid, sensor_range=sensor, prey_sensor_range=prey_sensor,
                      n_predators=n_predators, n_prey=n_prey)
    except ValueError as exc:
        assert not (fits and room), str(exc)
        assert ("grid_size" in str(exc)) if not fits else ("n_predators + n_prey" in str(exc))
    else:
        assert fits and room, (grid, sensor, prey_sensor, n_predators, n_prey)


# The MARL trainers' documented ranges (docs/baselines.md), written out here.
MARL_INT = {"agent_steps": (0, 10**11), "n_worlds": (1, 100_000), "seed": (0, 2**32 - 1),
            "epochs": (1, 100), "eval_every": (1, 10**6), "eval_episodes": (1, 10**6),
            "threads": (1, 256), "batch_frames": (1, 10**6)}
MARL_REAL = {"lr": (1e-8, 1.0), "gamma": (0.0, 1.0), "clip_epsilon": (1e-4, 10.0),
             "entropy_coef": (0.0, 10.0)}


@settings(max_examples=120, deadline=None)
@given(field=st.sampled_from(sorted(MARL_INT) + sorted(MARL_REAL)),
       value=st.one_of(st.integers(-(2**40), 2**40), st.floats(-1e12, 1e12), st.booleans(),
                       st.sampled_from([float("nan"), float("inf"), -1, 0, 1, 0.5, 1e-9,
                                        2**32, 100_001, 257, "3", None])))
@example(field="lr", value=-1.0)
@example(field="n_worlds", value=0)
@example(field="threads", value=257)
def test_marl_config_accepts_exactly_the_documented_ranges(field, value):
    """The MARL config check: a value outside its field's range (or of the wrong type) is a
    ValueError naming the field; one inside is accepted."""
    from baselines.marl import MarlConfig

    if field in MARL_INT:
        lo, hi = MARL_INT[field]
        ok = isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi
    else:
        lo, hi = MARL_REAL[field]
        ok = (isinstance(value, int | float) and not isinstance(value, bool)
              and math.isfinite(value) and lo <= value <= hi)
    try:
        MarlConfig(**{field: value})
    except ValueError as exc:
        assert field in str(exc), str(exc)
        assert not ok, (field, value, str(exc))
    else:
        assert ok, (field, value)


@settings(max_examples=80, deadline=None)
@given(depth=st.one_of(st.integers(0, 80), st.integers(80, 5000)),
       kind=st.sampled_from(["list", "dict", "mixed"]), decoy=st.text("[]{}\"\\ab", max_size=8))
@example(depth=65, kind="list", decoy="")
@example(depth=64, kind="dict", decoy="[[[")
def test_json_read_back_is_bounded_in_depth(tmp_path_factory, depth, kind, decoy):
    """The JSON depth bound: a document nesting deeper than 64 levels is one ValueError
    ("nests ..."), read from a file or a string; brackets inside strings do not count."""
    from pursuit_common.schema import MAX_JSON_DEPTH, loads, read_json

    leaf = json.dumps(decoy)
    text = leaf
    for k in range(depth):
        as_dict = kind == "dict" or (kind == "mixed" and k % 2)
        text = f'{{"k": {text}}}' if as_dict else f"[{text}]"
    path = tmp_path_factory.mktemp("json") / "config.json"
    path.write_text(text)
    for read in (lambda: loads(text, "config.json"), lambda: read_json(path)):
        try:
            read()
        except ValueError as exc:
            assert depth > MAX_JSON_DEPTH and "nests" in str(exc), (depth, str(exc)[:200])
        else:
            assert depth <= MAX_JSON_DEPTH, depth


@pytest.fixture(scope="module")
def marl_model(tmp_path_factory):
    from baselines.marl_policy import save_policy

    cfg = PursuitConfig()
    rng = np.random.default_rng(0)
    weights = [rng.normal(size=(8, cfg.obs_dim)).astype(np.float32), np.zeros(8, np.float32),
               rng.normal(size=(5, 8)).astype(np.float32), np.zeros(5, np.float32)]
    folder = tmp_path_factory.mktemp("marl") / "model"
    save_policy(folder, weights, algo="mappo", activation="tanh", act="argmax", config=cfg)
    return folder, weights, cfg


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(layer=st.integers(0, 3), spot=st.integers(0, 10**6),
       bad=st.sampled_from([float("nan"), float("inf"), -float("inf")]))
def test_marl_weights_with_a_non_finite_value_are_refused(marl_model, tmp_path, layer, spot, bad):
    """The non-finite-weight check: one NaN or infinity anywhere in a saved policy (with a
    sidecar whose hash matches it) is refused naming the array, by the API and by
    ``pursuit eval`` in one line."""
    import shutil

    from baselines.marl_policy import ModelFileError, load_weights, save_policy

    src, weights, cfg = marl_model
    assert all(np.array_equal(a, b) for a, b in zip(load_weights(src)[0], weights, strict=True))
    bad_weights = [w.copy() for w in weights]
    flat = bad_weights[layer].reshape(-1)
    flat[spot % flat.size] = bad
    folder = tmp_path / f"bad{layer}_{spot}"
    shutil.rmtree(folder, ignore_errors=True)
    save_policy(folder, bad_weights, algo="mappo", activation="tanh", act="argmax", config=cfg)
    name = f"{'w' if layer % 2 == 0 else 'b'}{layer // 2}"
    with pytest.raises(ModelFileError, match=f"{name} holds non-finite"):
        load_weights(folder)
    rc, err = run_cli(["eval", str(folder), "--episodes", "1"])
    assert rc == 2 and "non-finite" in err, err
    assert len([x for x in err.splitlines() if x.strip()]) == 1, err
