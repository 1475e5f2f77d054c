"""Inputs that used to crash the process or score nonsense: each is now a one-line ValueError."""

from __future__ import annotations

import numpy as np
import pytest

from evolution.network import NetworkSpec, random_genomes
from evolution.teams import EvolvedTeam
from pursuit.cli import main
from pursuit.teams import load_team
from pursuit_env import parallel_env
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit


@pytest.fixture(scope="module")
def core():
    return BatchedPursuit(PursuitConfig())


def test_observe_out_must_fit(core):
    state = core.reset(seed=0, n_worlds=3)
    good = np.empty((3, 20, 32), np.float32)
    assert core.observe(state, out=good) is good
    for bad, what in ((np.empty((3, 20, 16), np.float32), "shape"),
                      (np.empty((2, 20, 32), np.float32), "shape"),
                      (np.empty((3, 20, 32), np.float64), "dtype"),
                      (np.empty((3, 20, 64), np.float32)[:, :, ::2], "contiguous"),
                      ([[0.0]], "numpy array")):
        with pytest.raises(ValueError, match=what):
            core.observe(state, out=bad)
    ro = np.empty((3, 20, 32), np.float32)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="writeable"):
        core.observe(state, out=ro)


def test_state_of_another_game_is_refused(core):
    zeros = np.zeros((1, 20), np.int64)
    bigger = BatchedPursuit(PursuitConfig(grid_size=12)).reset(seed=0)
    fewer = BatchedPursuit(PursuitConfig(n_predators=10)).reset(seed=0)
    for state, field in ((bigger, "state.grid"), (fewer, "state.predators")):
        with pytest.raises(ValueError, match=field):
            core.step(state, zeros[:, : state.predators.shape[1]])
        with pytest.raises(ValueError, match=field):
            core.observe(state)
        with pytest.raises(ValueError, match=field):
            core.reset_done(state, np.ones(1, bool))


def test_positions_off_the_grid_or_unmarked_are_refused(core):
    state = core.reset(seed=0, n_worlds=2)
    bad = state.copy()
    bad.predators[1, 3] = (10, 0)  # row 10 on a 10 x 10 grid
    with pytest.raises(ValueError, match=r"state.predators\[1, 3\] = \[10, 0\] is outside"):
        core.step(bad, np.zeros((2, 20), np.int64))
    bad = state.copy()
    bad.prey[0, 0] = (-1, 5)
    with pytest.raises(ValueError, match="state.prey"):
        core.observe(bad)
    bad = state.copy()
    r, c = state.predators[0, 0]
    bad.grid[0, r, c] = 0  # the grid says empty where a predator stands
    with pytest.raises(ValueError, match="does not mark"):
        core.step(bad, np.zeros((2, 20), np.int64))
    bad = state.copy()
    bad.grid[0] = np.where(bad.grid[0] == 0, 7, bad.grid[0])
    with pytest.raises(ValueError, match="state.grid"):
        core.observe(bad)
    bad = state.copy()
    bad.predators = bad.predators.astype(np.int32)
    with pytest.raises(ValueError, match="dtype int64"):
        core.observe(bad)
    # the untouched state still steps
    core.step(state, np.zeros((2, 20), np.int64))


def test_seeds_out_of_range_and_unknown_keywords():
    core = BatchedPursuit()
    for seed in (2**63, -1, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            core.reset(seed=seed)
    a = core.reset(seed=2**63 - 1)
    b = core.reset(seed=0)
    assert not np.array_equal(a.rng, b.rng)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['n_preds'\]; allowed"):
        PursuitConfig(n_preds=3)
    with pytest.raises(ValueError, match="n_preds"):
        parallel_env(n_preds=3)
    with pytest.raises(ValueError, match="reward_adjacent"):
        PursuitConfig(reward_adjacent=1e39)
    with pytest.raises(ValueError, match="grid_size"):
        PursuitConfig(grid_size=100_000)


def _team(tmp_path, n_genomes):
    spec = NetworkSpec(n_descriptors=20)
    genomes = random_genomes(spec, (n_genomes,), np.random.default_rng(0))
    path = tmp_path / f"team{n_genomes}.npz"
    EvolvedTeam(genomes, spec, PursuitConfig()).save(path)
    return path


def test_team_must_fit_the_game(tmp_path, capsys):
    per_robot = _team(tmp_path, 20)
    shared = _team(tmp_path, 1)
    with pytest.raises(ValueError, match="n_predators 30 does not fit"):
        load_team(str(per_robot), PursuitConfig(n_predators=30))
    with pytest.raises(ValueError, match="sensor_range 3"):
        load_team(str(shared), PursuitConfig(sensor_range=3, grid_size=10))
    policy, game = load_team(str(shared), PursuitConfig(n_predators=30))  # one genome drives 30
    core = BatchedPursuit(game)
    state = core.reset(seed=0, n_worlds=2)
    assert policy(core.observe(state), state).shape == (2, 30)
    with pytest.raises(ValueError, match="obs must have shape"):
        EvolvedTeam.load(per_robot)(np.zeros((2, 30, 32), np.float32))
    for argv, match in ((["eval", str(per_robot), "--n-predators", "30"], "n_predators 30"),
                        (["eval", str(per_robot), "--sensor-range", "3"], "sensor_range 3")):
        assert main([*argv, "--episodes", "2"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err


def test_damaged_or_odd_team_files(tmp_path, capsys):
    good = _team(tmp_path, 1)
    data = good.read_bytes()
    with np.load(good) as z:
        meta = z["meta"]
    cases = {
        "empty.npz": b"",
        "truncated.npz": data[: len(data) // 2],
    }
    for name, raw in cases.items():
        (tmp_path / name).write_bytes(raw)
    np.savez(tmp_path / "sevens.npz", genomes=np.full((1, 400), 7, np.uint8), meta=meta)
    np.savez(tmp_path / "floats.npz", genomes=np.full((1, 400), 0.5), meta=meta)
    np.savez(tmp_path / "short.npz", genomes=np.zeros((1, 10), np.uint8), meta=meta)
    np.savez(tmp_path / "nometa.npz", genomes=np.zeros((1, 400), np.uint8))
    for name in ("empty.npz", "truncated.npz", "sevens.npz", "floats.npz", "short.npz",
                 "nometa.npz"):
        with pytest.raises(ValueError, match="not a valid team file"):
            EvolvedTeam.load(tmp_path / name)
        assert main(["eval", str(tmp_path / name), "--episodes", "2"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "not a valid team file" in err, err


@pytest.mark.parametrize("argv, match", [
    (["evolve", "--grid-size", "100000"], "--grid-size"),
    (["evolve", "--population", "1e9"], "--population"),
    (["evolve", "--population", "1000000000"], "--population"),
    (["evolve", "--episodes-per-generation", "1e9"], "--episodes-per-generation"),
    (["evolve", "--episodes-per-generation", "100000", "--population", "2000"], "GiB"),
    (["evolve", "--seed", "9223372036854775808"], "--seed"),
    (["evolve", "--eval-episodes", "0"], "--eval-episodes"),
    (["evolve", "--reward-adjacent", "1e39"], "reward_adjacent"),
    (["eval", "random", "--episodes", "1000000000000"], "--episodes"),
    (["eval", "random", "--seed", "9223372036854775808"], "--seed"),
    (["eval", "random", "--grid-size", "100000"], "--grid-size"),
    (["compare", "--episodes", "1e12"], "--episodes"),
])
def test_early_bounds_one_line_nothing_written(tmp_path, capsys, argv, match):
    out = tmp_path / "out"
    if argv[0] in ("evolve", "compare"):
        argv = [*argv, "--out", str(out)]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's own errors
        rc = e.code
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert match in err, err
    assert not out.exists()


def test_out_naming_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["evolve", "--out", str(f), "--generations", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a folder" in err, err
    assert f.read_text() == "x"


def test_baseline_train_bad_hyperparameter(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "m"
    for item, match in (("batch_size=0", "batch_size"), ("gamma=2", "gamma"),
                        ("net_arch=[0]", "net_arch"), ("learning_rate=nan", "learning_rate")):
        assert main(["baseline", "train", "ppo", "--timesteps", "100", "--out", str(out),
                     "--set", item]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err
    assert not out.exists()
