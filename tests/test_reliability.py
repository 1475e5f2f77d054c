"""Files read back, run folders and processes: no data loss, no traceback, no hang.

Every file the toolkit reads back is validated against its schema before use:
a malformed one is one line, exit code 2, with nothing written.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evolution.network import NetworkSpec
from evolution.run import evolve
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main

ROOT = Path(__file__).resolve().parents[1]
RUNFOLDER = ROOT / "evolution" / "runfolder.py"
DEEP = "[" * 100_000 + "]" * 100_000
TINY = ["--population", "16", "--descriptors", "20", "--final-episodes", "1", "--eval-episodes",
        "1", "--no-gif", "--no-progress", "--max-cycles", "5", "--episodes-per-generation", "1",
        "--restarts", "1", "--curriculum", "none"]


def run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code
    return int(rc), err.getvalue()


def refused(argv: list[str], match: str = "") -> str:
    rc, err = run_cli(argv)
    assert rc == 2, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert match in err, err
    return err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


# -- run folders: symlinked lock, refused runs, concurrent fresh runs --------------------
def test_a_symlinked_lock_is_never_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    for resume in (False, True):
        out = tmp_path / f"run{resume}"
        out.mkdir()
        if resume:
            (out / "config.json").write_text(json.dumps(EvolveConfig().to_dict()))
        (out / ".lock").symlink_to(victim)
        argv = ["evolve", "--resume", str(out)] if resume else ["evolve", "--out", str(out), *TINY]
        refused(argv, "symbolic link")
        assert victim.read_text() == "precious\n"
        assert (out / ".lock").is_symlink()


def test_a_refused_fresh_run_deletes_nothing_and_leaves_no_lock(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    names = (".draft.tmp", "holiday.tmp.gif", ".model.tmp.zip", ".config.json.abc.tmp.bak")
    for n in names:
        (out / n).write_text(n)
    before = snapshot(out)
    refused(["evolve", "--out", str(out), *TINY], "already holds files")
    assert snapshot(out) == before
    assert not (out / ".lock").exists()


# Each claimant reports "ready" once imported, races on "go", and a winner holds the folder
# until told to let go: the loser always tries while the folder is held, whatever the timing
# (no sleeps, no clock), so the outcome is the same on an idle or a loaded machine. The
# module is loaded from its file, without the package's numba kernels: a claimant starts in
# a fraction of a second.
CLAIM = textwrap.dedent("""
    import importlib.util, sys
    from pathlib import Path
    spec = importlib.util.spec_from_file_location("runfolder", sys.argv[2])
    runfolder = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(runfolder)
    out = Path(sys.argv[1])
    print("ready", flush=True)
    assert sys.stdin.readline() == "go\\n"
    try:
        with runfolder.locked(out, fresh=True):
            (out / "config.json").write_text("{}")
            print("claimed", flush=True)
            sys.stdin.readline()  # hold the folder until the test lets go
    except ValueError as exc:
        print(exc, file=sys.stderr)
        sys.exit(2)
""")


def test_two_fresh_runs_on_one_new_folder_20_trials(tmp_path):
    """Exactly one claims the folder; the other exits 2 in one line and touches nothing of it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for trial in range(20):
        out = tmp_path / f"new{trial}"
        procs = [subprocess.Popen([sys.executable, "-c", CLAIM, str(out), str(RUNFOLDER)],
                                  env=env, text=True, stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
                 for _ in range(2)]
        try:
            assert [p.stdout.readline() for p in procs] == ["ready\n"] * 2, trial
            for p in procs:  # both start at once: a true race for the lock
                p.stdin.write("go\n")
                p.stdin.flush()
            # The winner prints "claimed" and waits; the loser prints nothing and exits, so
            # reading both lines returns only once the loser has made its attempt and ended.
            said = [p.stdout.readline() for p in procs]
            assert sorted(said) == ["", "claimed\n"], (trial, said)
            for p in procs:
                p.stdin.close()  # the winner lets go
            codes = [p.wait(timeout=120) for p in procs]
            errs = [p.stderr.read() for p in procs]
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
        loser = said.index("")
        assert codes[loser] == 2 and codes[1 - loser] == 0, (trial, codes, errs)
        lines = [x for x in errs[loser].splitlines() if x.strip()]
        assert len(lines) == 1 and "in use by another run" in lines[0], (trial, errs)
        assert errs[1 - loser] == "", (trial, errs)
        assert sorted(p.name for p in out.iterdir()) == [".lock", "config.json"], trial
        assert (out / "config.json").read_text() == "{}"


def test_two_fresh_evolve_commands_at_once(tmp_path):
    """End to end: two ``pursuit evolve --out NEW`` at once, one runs, the other exits 2."""
    out = tmp_path / "new"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PURSUIT_NO_PROGRESS": "1"}
    argv = [sys.executable, "-m", "pursuit.cli", "evolve", "--out", str(out), "--generations",
            "40", *TINY]
    procs = [subprocess.Popen(argv, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                              text=True) for _ in range(2)]
    codes = sorted(p.wait(timeout=300) for p in procs)
    errs = [p.stderr.read() for p in procs]
    assert codes == [0, 2], (codes, errs)
    assert any("in use by another run" in e or "already holds files" in e for e in errs), errs
    assert (out / "summary.json").is_file() and (out / "team.npz").is_file()


# -- bounded JSON in every reader ---------------------------------------------------------
def test_deep_json_is_one_line_in_every_reader(tmp_path):
    from baselines import sb3_agents
    from baselines.cli import load_config as game_config_file
    from baselines.curriculum import parse_curriculum
    from baselines.model_files import serialized_keys
    from pursuit.teams import evolved_cost

    deep = tmp_path / "deep.json"
    deep.write_text(DEEP)
    for call in (lambda: game_config_file(str(deep)), lambda: parse_curriculum(str(deep)),
                 lambda: parse_curriculum(DEEP)):
        with pytest.raises(ValueError, match="nests"):
            call()
    model = tmp_path / "m"
    model.mkdir()
    with zipfile.ZipFile(model / "model.zip", "w") as z:
        z.writestr("data", DEEP)
    with pytest.raises(ValueError, match="nests"):
        serialized_keys(model / "model.zip")
    (model / "model.json").write_text(DEEP)
    with pytest.raises(ValueError, match="nests"):
        sb3_agents.read_sidecar(model)
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text(DEEP)
    with pytest.raises(ValueError, match="nests"):
        evolved_cost(run / "team.npz")
    # The CLI: compare --config, baseline --curriculum, evolve --resume with a deep config.json.
    refused(["compare", "--config", str(deep), "--teams", "random", "--episodes", "1",
             "--out", str(tmp_path / "cmp")], "nests")
    assert not (tmp_path / "cmp").exists()
    refused(["baseline", "train", "ppo", "--curriculum", str(deep), "--out",
             str(tmp_path / "bl")], "nests")
    (run / "summary.json").unlink()
    (run / "config.json").write_text(DEEP)
    refused(["evolve", "--resume", str(run)], "nests")
    assert snapshot(run) == {"config.json": DEEP.encode()}


def test_summary_json_that_is_not_an_object_is_one_line(tmp_path):
    from evolution.teams import EvolvedTeam
    from pursuit_env.config import PursuitConfig

    spec = NetworkSpec(n_descriptors=20)
    EvolvedTeam(np.zeros((1, spec.genome_bits), np.uint8), spec, PursuitConfig()).save(
        tmp_path / "team.npz")
    for bad in ("[1, 2]", '{"env_steps": "many"}', DEEP):
        (tmp_path / "summary.json").write_text(bad)
        refused(["compare", "--teams", str(tmp_path), "--episodes", "1", "--out",
                 str(tmp_path / "cmp")], "summary.json")


def test_model_zip_entries_are_capped_before_reading(tmp_path, monkeypatch):
    from baselines import model_files

    path = tmp_path / "model.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("data", "{}")
        z.writestr("policy.pth", b"\0" * (2 * 2**20))
    monkeypatch.setattr(model_files, "MAX_ZIP_ENTRY", 2**20)
    read = []
    monkeypatch.setattr(zipfile.ZipFile, "read", lambda self, name: read.append(name))
    with pytest.raises(ValueError, match="policy.pth.*above the"):
        model_files.serialized_keys(path)
    assert read == []


# -- config.json and flags ---------------------------------------------------------------
def test_config_json_of_the_wrong_kind_is_refused(tmp_path):
    from evolution import files

    for text, match in (("[]", "must hold a JSON object"),
                        ('{"same_episodes": "yes"}', "same_episodes must be true or false"),
                        ('{"operators": [1]}', "operators must be an object"),
                        ('{"network": {"n_descriptors": 20, "colour": 1}}', "unknown key"),
                        ('{"stages": [{"generations": 5, "env": 3}]}', "stages[0].env")):
        (tmp_path / "config.json").write_text(text)
        with pytest.raises(ValueError, match=match.replace("[", r"\[")):
            files.read_config(tmp_path / "config.json")
        refused(["evolve", "--resume", str(tmp_path)], match.split("[")[0])
    with pytest.raises(ValueError, match="same_episodes"):
        EvolveConfig(same_episodes="yes")


def test_cmaes_refuses_the_flags_it_ignores(tmp_path):
    for flag in ("--mutation-rate=0.1", "--crossover-rate=0.5", "--mutation-unit=bit"):
        refused(["evolve", "--method", "cmaes", flag, "--out", str(tmp_path / "x")],
                f"does not use {flag.split('=')[0]}")
    assert not (tmp_path / "x").exists()


def test_resume_with_the_runs_own_curriculum_is_accepted():
    import argparse

    from evolution import cli_checks, commands

    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    commands.register(sub)
    parser = sub.choices["evolve"]
    for method, name in (("tournament-2d", "none"), ("tournament-2d", "encircle"),
                         ("cmaes", "encircle"), ("cmaes", "none")):
        saved = commands.config_from_args(parser.parse_args(
            ["--method", method, "--curriculum", name])).to_dict()
        for typed in ("none", "encircle"):
            argv = ["--resume", "r", "--curriculum", typed]
            args = parser.parse_args(argv)
            given = cli_checks.given_dests(parser, argv)
            if typed == name:
                cli_checks.check_resume_flags(args, given, saved, commands.PAPER_PRESET)
            else:
                with pytest.raises(ValueError, match="--curriculum"):
                    cli_checks.check_resume_flags(args, given, saved, commands.PAPER_PRESET)


def test_resume_with_curriculum_none_end_to_end(tmp_path):
    out = tmp_path / "run"
    assert run_cli(["evolve", "--out", str(out), "--generations", "2", *TINY])[0] == 0
    rc, err = run_cli(["evolve", "--resume", str(out), "--curriculum", "none", "--generations",
                       "3", "--no-progress", "--no-gif"])
    assert rc == 0, err


# -- early bounds of curriculum stages -----------------------------------------------------
@pytest.mark.parametrize("stage,match", [
    ({"generations": 5, "episodes_per_generation": 10**6}, "stages[0].episodes_per_generation"),
    ({"generations": 5, "env": {"grid_size": 1000, "n_predators": 10_000, "max_cycles": 10_000}},
     "stages[0].episodes_per_generation"),
    ({"generations": 5, "env": {"grid_size": 1000}, "episodes_per_generation": 200},
     "stages[0].episodes_per_generation 200 x population"),
    ({"generations": 5, "env": {"max_cycles": 10**6}, "episodes_per_generation": 10},
     "stages[0].episodes_per_generation"),
    ({"generations": 10**9}, "stages[0].generations"),
])
def test_curriculum_stages_get_the_runs_own_early_bounds(stage, match):
    import tracemalloc

    # The bound is checked before anything of the stage's size exists: measured in bytes
    # allocated rather than seconds, so that a loaded machine cannot fail the test.
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=match.replace("[", r"\[")):
            EvolveConfig(stages=(stage,), restarts=2)  # the config checks its bounds when built
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 * 2**20, peak


# -- the API --------------------------------------------------------------------------------
def test_api_type_errors_name_the_argument():
    from pursuit_env import PursuitParallelEnv
    from pursuit_env.core import BatchedPursuit

    with pytest.raises(TypeError, match="config must be a PursuitConfig"):
        BatchedPursuit(config="x")
    env = PursuitParallelEnv()
    with pytest.raises(TypeError, match="options must be a dict"):
        env.reset(options=5)


def test_capture_rate_interval_stays_in_0_1():
    from pursuit_env.evaluate import summarize

    cap = np.zeros(30)
    cap[:1] = 1
    m = {"team_reward": cap.copy(), "captured_steps": cap.copy(), "capture_events": cap.copy(),
         "captured": cap}
    s = summarize(m)["captured"]
    assert 0.0 <= s["ci_low"] <= s["mean"] <= s["ci_high"] <= 1.0
    assert s["ci_low"] > 0.0  # Wilson: one capture in 30 is not "maybe none"
    assert summarize({k: np.ones(5) for k in m})["captured"]["ci_high"] == 1.0


# -- checkpoints: every key, each method's state ---------------------------------------------
METHODS = {"tournament-2d": 16, "cmaes": 8, "map-elites": 16, "total": 16, "hybrid": 20}


def method_config(method: str, generations: int = 4) -> EvolveConfig:
    return EvolveConfig(method=method, population=METHODS[method], generations=generations,
                        checkpoint_every=1, final_episodes=1,
                        network=NetworkSpec(n_descriptors=100 if method == "cmaes" else 20),
                        env={"max_cycles": 5})


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """One resumable run folder per method, stopped after 2 of 4 generations."""
    root = tmp_path_factory.mktemp("ckpt")
    out = {}
    for method in METHODS:
        folder = root / method
        evolve(method_config(method), folder, progress=False, gif=False, eval_episodes=1,
               stop_after=2)
        out[method] = folder
    return out


def mutations(data: dict[str, np.ndarray]):
    """(name, mutated arrays) for every key: missing, wrong dtype, wrong shape, bad values."""
    for key in sorted(data):
        a = data[key]
        yield f"{key}: missing", {k: v for k, v in data.items() if k != key}
        if key == "config":
            yield f"{key}: deep", {**data, key: np.array(DEEP)}
            yield f"{key}: list", {**data, key: np.array("[1, 2]")}
            continue
        other = np.float64 if a.dtype != np.float64 else np.int64
        yield f"{key}: dtype", {**data, key: a.astype(other)}
        if a.ndim:
            yield f"{key}: shape", {**data, key: a[:-1] if len(a) > 1 else np.concatenate([a, a])}
        else:
            yield f"{key}: shape", {**data, key: a.reshape(1)}
        if a.dtype.kind == "f" and a.size:
            for bad in (np.nan, 1e300, -np.inf):
                b = a.copy()
                with np.errstate(all="ignore"):
                    b.reshape(-1)[-1] = bad
                if not (key in ("fitness", "method_archive_objective", "method_archive_measures")
                        and np.isnan(bad)):
                    yield f"{key}: {bad}", {**data, key: b}
        if a.dtype == np.uint8 and a.size:
            b = a.copy()
            b.reshape(-1)[0] = 7
            yield f"{key}: value 7", {**data, key: b}


def _load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_every_checkpoint_key_of_every_method_is_validated(folders, tmp_path):
    """API level, exhaustively: each mutation is a ValueError naming the entry."""
    for method, folder in folders.items():
        data = _load(folder / "checkpoint.npz")
        assert any(k.startswith("method_") for k in data) == (
            method in ("cmaes", "map-elites", "hybrid"))
        n = 0
        for name, bad in mutations(data):
            path = tmp_path / "c.npz"
            np.savez(path, **bad)
            evo = Evolution(method_config(method), [0])
            with pytest.raises(ValueError) as exc:
                evo.load_checkpoint(path)
                raise AssertionError(f"{method}: {name} was accepted")
            msg = str(exc.value)
            key = name.split(":")[0]
            assert key in msg or (key == "version" and "version" in msg) or (
                key == "config" and "config" in msg), (method, name, msg)
            assert "\n" not in msg
            n += 1
        assert n > 20


def test_nan_fitness_where_a_method_always_has_one_is_refused(folders, tmp_path):
    for method in ("cmaes", "map-elites", "total"):
        data = _load(folders[method] / "checkpoint.npz")
        data["fitness"][0, -1 if method != "total" else 0] = np.nan
        np.savez(tmp_path / "c.npz", **data)
        with pytest.raises(ValueError, match="fitness holds NaN"):
            Evolution(method_config(method), [0]).load_checkpoint(tmp_path / "c.npz")


def test_a_valid_checkpoint_still_resumes_identically(folders, tmp_path):
    """The validator accepts what the toolkit writes: resume == uninterrupted (CMA-ES, whose
    whole state is bounded floats; the other methods' resumes are checked elsewhere)."""
    for method in ("cmaes",):
        whole = evolve(method_config(method), None, progress=False, gif=False, eval_episodes=1)
        evo = Evolution(method_config(method), [0])
        evo.load_checkpoint(folders[method] / "checkpoint.npz")
        while evo.generation < 4:
            evo.step()
        assert np.array_equal(evo.metrics[0], whole.metrics)


FILE_KINDS = ["checkpoint", "config", "summary", "stage", "sidecar"]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(FILE_KINDS), method=st.sampled_from(sorted(METHODS)),
       pick=st.integers(0, 10**6))
def test_fuzz_malformed_files_are_one_line_exit_2_nothing_written(folders, tmp_path_factory,
                                                                   kind, method, pick):
    """The CLI on a malformed checkpoint (every key, each method's state), config.json,
    summary.json, curriculum stage or model sidecar: one line, exit 2, and
    the folder byte-for-byte as it was."""
    import shutil

    work = tmp_path_factory.mktemp("fuzz")
    folder = work / "run"
    shutil.copytree(folders[method], folder)
    if kind == "checkpoint":
        options = list(mutations(_load(folder / "checkpoint.npz")))
        name, bad = options[pick % len(options)]
        (folder / "checkpoint.npz").unlink()
        np.savez(folder / "checkpoint.npz", **bad)
        argv = ["evolve", "--resume", str(folder), "--no-progress", "--no-gif"]
    elif kind in ("config", "stage"):
        saved = json.loads((folder / "config.json").read_text())
        if kind == "config":
            keys = sorted(saved)
            key = keys[pick % len(keys)]
            saved[key] = [None, "yes", [], {}, 1e300, -1][pick % 6]
        else:
            saved["stages"] = [[{"generations": 1, "episodes_per_generation": 10**7},
                                {"generations": 1, "env": {"grid_size": 1000, "n_predators":
                                                           10_000}},
                                {"generations": "5"}, {"generations": 1, "env": []},
                                {"generations": 1, "capture_bonus": float("nan")},
                                "stage"][pick % 6]]
        (folder / "config.json").write_text(json.dumps(saved))
        (folder / "checkpoint.npz").unlink()  # else the checkpoint's copy would be used
        argv = ["evolve", "--resume", str(folder), "--no-progress", "--no-gif"]
    elif kind == "summary":
        from evolution.teams import EvolvedTeam
        from pursuit_env.config import PursuitConfig

        spec = NetworkSpec(n_descriptors=20)
        EvolvedTeam(np.zeros((1, spec.genome_bits), np.uint8), spec, PursuitConfig()).save(
            folder / "team.npz")
        (folder / "summary.json").write_text(
            ["[1, 2]", "{}x", DEEP, '{"env_steps": -5}', '{"held_out": []}',
             '{"wall_seconds": NaN}'][pick % 6])
        argv = ["eval", str(folder), "--episodes", "1"]
    else:
        folder = work / "model"
        folder.mkdir()
        with zipfile.ZipFile(folder / "model.zip", "w") as z:
            z.writestr("data", "{}")
        (folder / "model.json").write_text(
            ['[1]', DEEP, '{"algo": "a2c"}', '{"algo": "ppo", "config": []}',
             '{"algo": "ppo", "timesteps": -1}', '{"algo": "ppo", "hyperparameters": 3}'][pick % 6])
        argv = ["eval", str(folder), "--episodes", "1"]
    before = snapshot(folder)
    refused(argv)
    assert snapshot(folder) == before


# -- pursuit experiment: a locked sweep folder, workers that die with the parent ------------
def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.add(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _ends(pid: int, within_s: float) -> bool:
    """Whether process ``pid`` (not a child of ours) ends, waited for on its pidfd."""
    import select

    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        if not select.select([fd], [], [], within_s)[0]:
            return False
    finally:
        os.close(fd)
    return not _alive(pid)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_an_experiment_leaves_no_worker(tmp_path):
    out = tmp_path / "sweep"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PURSUIT_NO_PROGRESS": "1"}
    p = subprocess.Popen([sys.executable, "-m", "pursuit.cli", "experiment", "fig9", "--out",
                          str(out), "--runs", "2", "--chunk-runs", "1", "--generations",
                          "100000000", "--workers", "2", "--checkpoint-every", "0",
                          "--no-progress", "--no-analysis"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         start_new_session=True)
    try:
        deadline = time.time() + 240
        kids: set[int] = set()
        while time.time() < deadline and len(kids) < 3:  # the queue's server + 2 workers
            time.sleep(0.5)
            kids = {k for k in _children(p.pid)
                    if "resource_tracker" not in Path(f"/proc/{k}/cmdline").read_text()}
            assert p.poll() is None, p.stderr.read()
        assert len(kids) >= 3, kids
        # A second sweep on the folder is refused at once (the folder is locked).
        refused(["experiment", "fig9", "--out", str(out), "--runs", "2", "--no-progress"],
                "in use by another sweep")
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        # Wait for each worker's end on its pidfd (no polling): the bound only keeps a
        # worker that never ends from hanging the suite.
        left = [k for k in kids if not _ends(k, within_s=300)]
        assert not left, f"workers outlived their parent: {left}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
