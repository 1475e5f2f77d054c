"""Property: no input through the CLI or the API crashes or prints a traceback.

Each CLI rejection is one line on stderr with exit code 2; each API rejection
is a ValueError naming the field. Values are drawn from hostile ranges (huge,
negative, fractional, non-numeric, overflowing) for the flags that size work.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evolution import runfolder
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


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flag=st.sampled_from(EVOLVE_FLAGS), value=HOSTILE_NUMBERS)
def test_evolve_flags_never_crash(tmp_path, flag, value):
    """Every check runs before the folder's lock is taken: holding the lock here turns an
    accepted command into a refusal without any work, and nothing may be written."""
    out = tmp_path / "held"
    with runfolder.locked(out):
        rc, err = run_cli(["evolve", "--out", str(out), "--no-gif", "--no-progress",
                           f"{flag}={value}"])
        assert_clean(rc, err)
        assert rc == 2
        assert [p.name for p in out.iterdir()] == [runfolder.LOCK_FILE]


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
def test_config_accepts_or_names_the_field(field, value):
    try:
        PursuitConfig(**{field: value})
    except ValueError as exc:
        assert field in str(exc), str(exc)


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


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(EVOLVE_FIELDS),
       value=st.one_of(st.integers(min_value=-(2**70), max_value=2**70), st.floats(),
                       st.booleans(), st.none()))
def test_evolve_api_rejects_by_field_before_any_work(tmp_path, field, value):
    """``evolve(EvolveConfig(...))``: a bad size is a ValueError naming it, before the folder
    is touched (the held lock refuses whatever passes, so nothing runs)."""
    from evolution.run import evolve
    from evolution.trainer import EvolveConfig

    out = tmp_path / "held"
    with runfolder.locked(out):
        try:
            kw = {} if field == "eval_episodes" else {field: value}
            config = EvolveConfig(**kw)
            evolve(config, out, progress=False, gif=False,
                   eval_episodes=value if field == "eval_episodes" else 1)
        except ValueError as exc:
            msg = str(exc)
            assert field in msg or "in use" in msg, msg
        else:
            raise AssertionError("the held lock must refuse an accepted run")
        assert [p.name for p in out.iterdir()] == [runfolder.LOCK_FILE]
