"""``PursuitTorchEnv``: partial resets against the PettingZoo ParallelEnv, the real dones of
``_reset``, and no bad action or held world crashing the process (fuzzed in a subprocess, so a
segfault fails the test instead of killing pytest)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402

import pursuit_env  # noqa: E402
from baselines.torchrl_env import GROUP, PursuitTorchEnv  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.core import BatchedPursuit  # noqa: E402
from pursuit_env.world import NAMES  # noqa: E402

GAME = PursuitConfig(grid_size=7, n_predators=5, max_cycles=6)
ROOT = Path(__file__).resolve().parents[1]


def _reset(env: PursuitTorchEnv, mask: list[bool] | None = None) -> TensorDict:
    if mask is None:
        return env.reset()
    return env.reset(TensorDict({"_reset": torch.tensor(mask).reshape(-1, 1)},
                                batch_size=env.batch_size))


def _step(env: PursuitTorchEnv, actions: np.ndarray) -> TensorDict:
    td = TensorDict({GROUP: TensorDict({"action": torch.as_tensor(actions)},
                                       batch_size=(env.n_worlds, env.config.n_predators))},
                    batch_size=env.batch_size)
    return env.step(td)["next"]


def _obs(td: TensorDict, b: int) -> np.ndarray:
    return td[GROUP, "observation"][b].numpy()


def _pz_obs(obs: dict) -> np.ndarray:
    return np.stack([obs[f"predator_{i}"] for i in range(len(obs))]).astype(np.float32)


def _play(env: PursuitTorchEnv, pz, rng: np.random.Generator, steps: int) -> TensorDict:
    """``steps`` steps of the same random actions in every world and in the ParallelEnv."""
    td = None
    for _ in range(steps):
        a = rng.integers(0, 5, (env.n_worlds, env.config.n_predators))
        td = _step(env, a)
        pz.step({f"predator_{i}": int(a[0, i]) for i in range(env.config.n_predators)})
    return td


@pytest.mark.parametrize("seed", [0, 5, 2**40])
def test_partial_resets_match_the_parallel_env(seed):
    env = PursuitTorchEnv(3, GAME, seed=seed)
    pz = pursuit_env.parallel_env(**GAME.to_dict())
    td = _reset(env)
    np.testing.assert_array_equal(_obs(td, 0), _pz_obs(pz.reset(seed=seed)[0]))
    rng = np.random.default_rng(seed % 97)
    td = _play(env, pz, rng, GAME.max_cycles)  # every episode ends (truncated)
    assert td["done"].all() and td["truncated"].all()
    before = {n: getattr(env.world, n).copy() for n in NAMES}
    # Unseeded: world 0 continues its generator, as the ParallelEnv's unseeded reset does.
    td = _reset(env, [True, False, False])
    np.testing.assert_array_equal(_obs(td, 0), _pz_obs(pz.reset()[0]))
    for n in NAMES:  # the other worlds play on untouched
        np.testing.assert_array_equal(getattr(env.world, n)[1:], before[n][1:], err_msg=n)
    assert td["done"].reshape(-1).tolist() == [False, True, True]  # their real dones
    assert td["truncated"].reshape(-1).tolist() == [False, True, True]
    # Seeded: only the masked world is re-placed, from (seed, b) of the sequence.
    td = _reset(env, [False, True, True])
    _play(env, pz, rng, 2)
    before = {n: getattr(env.world, n).copy() for n in NAMES}
    env.set_seed(seed + 1)
    td = _reset(env, [False, True, False])
    fresh = BatchedPursuit(GAME).reset(seed=seed + 1, n_worlds=1, world_offset=1)
    for n in NAMES:
        np.testing.assert_array_equal(getattr(env.world, n)[1], getattr(fresh, n)[0], err_msg=n)
        np.testing.assert_array_equal(getattr(env.world, n)[[0, 2]], before[n][[0, 2]], err_msg=n)
    assert not td["done"].any()  # two steps in: no episode over
    env.set_seed(seed + 2)
    td = _reset(env, [True, False, False])
    np.testing.assert_array_equal(_obs(td, 0), _pz_obs(pz.reset(seed=seed + 2)[0]))


def test_a_held_world_is_returned_as_it_is_and_a_finished_one_starts_anew():
    env = PursuitTorchEnv(2, GAME, seed=1)
    env.reset()
    _step(env, np.zeros((2, GAME.n_predators), np.int64))
    running = env.world.copy()
    env.hold(running.copy())
    td = _reset(env)  # a restored world is observed, not re-placed
    assert not td["done"].any()
    for n in NAMES:
        np.testing.assert_array_equal(getattr(env.world, n), getattr(running, n), err_msg=n)
    for _ in range(GAME.max_cycles - 1):
        td = _step(env, np.zeros((2, GAME.n_predators), np.int64))
    assert td["truncated"].all()
    finished = env.world.copy()
    env.hold(finished.copy())
    td = _reset(env)  # over: each world starts its next episode from its own generator
    assert not td["done"].any() and (env.world.t == 0).all()
    core = BatchedPursuit(GAME)
    core.reset_done(finished, np.ones(2, np.bool_))
    np.testing.assert_array_equal(env.world.predators, finished.predators)


def test_ended_reads_terminated_and_truncated_from_the_state():
    game = GAME.replace({"end_on_capture": True})
    env = PursuitTorchEnv(3, game, seed=0)
    env.reset()
    w = env.world.copy()
    w.t[:] = [3, GAME.max_cycles, 0]
    w.encircled[:] = [[True], [False], [True]]
    env.world = w
    term, trunc = env.ended()
    assert term.tolist() == [True, False, False] and trunc.tolist() == [False, True, False]


def test_the_unchecked_path_plays_the_same_game():
    rng = np.random.default_rng(0)
    a, b = PursuitTorchEnv(4, GAME, seed=2), PursuitTorchEnv(4, GAME, seed=2, validate=False)
    _reset(a), _reset(b)
    for _ in range(GAME.max_cycles):
        act = rng.integers(0, 5, (4, GAME.n_predators))
        ta, tb = _step(a, act), _step(b, act)
        assert (ta == tb).all()


def test_bad_actions_and_worlds_raise_clear_errors():
    env = PursuitTorchEnv(2, GAME, seed=0)
    td = _reset(env)
    for bad in (torch.full((2, 5), 99), torch.full((2, 5), 2**40), torch.full((2, 5), 255,
                                                                          dtype=torch.uint8)):
        with pytest.raises(ValueError, match=r"actions must be integers in 0\.\.4"):
            _step(env, bad)
    other = PursuitTorchEnv(2, GAME.replace({"grid_size": 9}), seed=0)
    other.reset()
    with pytest.raises(ValueError, match="held world does not fit this env's game: state.grid"):
        env.hold(other.world)
    w = env.world.copy()
    w.predators[1, 2] = [3, 50]
    with pytest.raises(ValueError, match=r"predators\[1, 2\] = \[3, 50\] is outside the grid"):
        env.hold(w)
    with pytest.raises(ValueError, match="outside the grid"):
        env.world = w
    assert td is not None


FUZZ = textwrap.dedent(r'''
    import sys, warnings
    import numpy as np, torch
    from hypothesis import given, settings, strategies as st, HealthCheck
    from tensordict import TensorDict
    from baselines.torchrl_env import GROUP, PursuitTorchEnv
    from pursuit_env.config import PursuitConfig

    warnings.simplefilter("ignore")
    GAME = PursuitConfig(grid_size=7, n_predators=5, max_cycles=6)
    ENV = PursuitTorchEnv(2, GAME, seed=0)
    ENV.reset()
    CLEAR = (ValueError, TypeError, RuntimeError)
    seen = {"raised": 0, "played": 0}

    def step(actions):
        td = TensorDict({GROUP: TensorDict({"action": actions}, batch_size=(2, 5))},
                        batch_size=ENV.batch_size) if actions.shape[:2] == (2, 5) else \
            TensorDict({GROUP: {"action": actions}}, batch_size=ENV.batch_size)
        return ENV.step(td)

    DTYPES = [torch.int8, torch.uint8, torch.int16, torch.int32, torch.int64, torch.float32,
              torch.float64, torch.bool]
    BIG = [0, 4, 5, 99, 255, -1, -128, 2**31, 2**40, 2**62, -2**63]

    @settings(max_examples=300, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(dtype=st.sampled_from(DTYPES), values=st.lists(st.sampled_from(BIG) | st.integers(-9, 9),
           min_size=10, max_size=10), shape=st.sampled_from([(2, 5), (2, 5, 1), (10,)]))
    def fuzz_actions(dtype, values, shape):
        try:
            a = torch.tensor(values, dtype=torch.int64).to(dtype).reshape(shape)
        except (RuntimeError, OverflowError):
            return
        try:
            step(a)
            seen["played"] += 1
            assert a.to(torch.int64).min() >= 0 and a.to(torch.int64).max() <= 4, values
        except CLEAR as exc:
            assert "\n" not in str(exc) and str(exc)
            seen["raised"] += 1
            ENV.reset()

    FIELDS = ["predators", "prey", "grid", "t", "rng", "encircled", "team_reward",
              "captured_steps", "capture_events", "first_capture", "prey_memory"]

    @settings(max_examples=300, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(field=st.sampled_from(FIELDS), index=st.integers(0, 9), value=st.sampled_from(BIG),
           grid=st.sampled_from([7, 7, 5, 9]), n_worlds=st.sampled_from([2, 2, 1, 3]),
           n_pred=st.sampled_from([5, 5, 4]))
    def fuzz_worlds(field, index, value, grid, n_worlds, n_pred):
        donor = PursuitTorchEnv(n_worlds, GAME.replace({"grid_size": grid, "n_predators": n_pred}),
                                seed=index)
        donor.reset()
        w = donor.world.copy()
        arr = getattr(w, field).reshape(-1)
        try:
            arr[index % arr.size] = value
        except (OverflowError, ValueError):
            pass
        try:
            ENV.hold(w)
        except CLEAR as exc:
            assert "\n" not in str(exc) and str(exc)
            seen["raised"] += 1
            return
        ENV.reset()
        for _ in range(GAME.max_cycles + 1):
            step(torch.randint(0, 5, (2, 5)))
        seen["played"] += 1

    fuzz_actions()
    fuzz_worlds()
    ENV.reset()
    for bad in (torch.full((2, 5), 99), torch.full((2, 5), 2**40),
                torch.full((2, 5), 255, dtype=torch.uint8)):
        try:
            step(bad)
            sys.exit("an out-of-range action was played")
        except ValueError:
            pass
    print("fuzz ok", seen["raised"], seen["played"])
''')


@pytest.mark.slow
def test_no_bad_action_or_world_crashes_the_process(tmp_path):
    script = tmp_path / "fuzz.py"
    script.write_text(FUZZ)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-2000:], proc.stderr[-4000:])
    raised, played = (int(x) for x in proc.stdout.split("fuzz ok")[1].split())
    assert raised > 100 and played > 20  # both refusals and valid inputs were exercised
