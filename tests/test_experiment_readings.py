"""``pursuit experiment readings``: the registry of readings, the literal base being
``pursuit evolve --paper``, a reduced sweep end to end, kill and resume, bad input."""

import csv
import json

import numpy as np
import pytest

from evolution.experiments import chunk as chunk_mod
from evolution.experiments import sweep as sweep_mod
from evolution.experiments.readings import (
    COMBINATIONS,
    LITERAL_BASE,
    READINGS,
    SINGLE,
    ReadingSetting,
    ReadingsSweep,
    merge,
    reading_settings,
)
from evolution.experiments.sweep import SweepSpec
from evolution.trainer import EvolveConfig
from pursuit.cli import main as pursuit

LITERAL = EvolveConfig.from_dict(merge(EvolveConfig().to_dict(), LITERAL_BASE)).to_dict()
TWO = "literal,prey-sees-1"


def test_literal_base_is_pursuit_evolve_paper(tmp_path):
    # the configuration `pursuit evolve --paper` itself writes, all but the run's length
    run = tmp_path / "paper"
    assert pursuit(["evolve", "--paper", "--generations", "0", "--out", str(run), "--no-gif",
                    "--eval-episodes", "1", "--no-progress"]) == 0
    paper = EvolveConfig.from_dict(json.loads((run / "config.json").read_text())).to_dict()
    literal = ReadingSetting("tournament-2d", 0.6, 0.03).evolve_config(
        EvolveConfig.from_dict(LITERAL), 0).to_dict()
    assert literal == paper


def test_every_single_reading_changes_one_option_and_is_valid():
    for name, r in SINGLE.items():
        leaves = [(k, kk) for k, v in r.overrides.items()
                  for kk in (v if isinstance(v, dict) else [None])]
        assert len(leaves) == (0 if name == "literal" else 1), name
        assert r.paper and r.description
        cfg = ReadingSetting("tournament-linear", 0.6, 0.03, name).evolve_config(
            EvolveConfig.from_dict(LITERAL), 10)
        # the Table 4 cell's own method and rates, whatever the reading
        assert (cfg.method, cfg.operators.crossover_rate, cfg.operators.mutation_rate) == \
            ("tournament-linear", 0.6, 0.03)
        d, lit = cfg.to_dict(), {**LITERAL, "method": "tournament-linear", "generations": 10}
        changed = sorted((k, kk) for k in d for kk in (d[k] if isinstance(d[k], dict) else [None])
                         if (d[k].get(kk) if kk else d[k]) != (lit[k].get(kk) if kk else lit[k]))
        assert changed == sorted(leaves), name
    for name, parts in COMBINATIONS.items():
        assert len(parts) >= 2 and all(p in SINGLE and p != "literal" for p in parts)
        want: dict = {}
        for p in parts:
            want = merge(want, SINGLE[p].overrides)
        assert READINGS[name].overrides == want
        assert READINGS[name].verdict == max((SINGLE[p].verdict for p in parts),
                                             key=("literal", "for", "open", "against").index)


def test_configuration_names_and_filters():
    s = reading_settings("ties-random", "2d,total")
    assert [x.name for x in s] == ["ties-random__2d_cp0.6_mp0.03", "ties-random__total_cp0.6_mp0.03"]
    assert len(reading_settings()) == 3 * len(READINGS)
    with pytest.raises(ValueError, match="unknown readings nope; choose from literal"):
        reading_settings("literal,nope")
    with pytest.raises(ValueError, match="unknown methods 3d"):
        reading_settings(None, "3d")


def _chunks(out):
    data = {}
    for f in sorted((out / "chunks").rglob("*.npz")):
        with np.load(f) as z:
            data[str(f.relative_to(out))] = {k: z[k] for k in z.files if k not in ("wall_s", "pid")}
    return data


def test_reduced_readings_sweep_end_to_end(tmp_path, capsys):
    out = tmp_path / "r"
    args = ["experiment", "readings", "--readings", TWO, "--methods", "linear", "--runs", "2",
            "--generations", "30", "--out", str(out), "--workers", "1", "--snapshots", "2",
            "--phase-episodes", "3", "--heldout-episodes", "20", "--no-progress",
            "--checkpoint-every", "10"]
    assert pursuit(args) == 0
    for f in ("sweep.json", "timing.json", "runs.npz", "curves.csv", "heldout.csv",
              "readings.md", "readings.csv", "phases.csv", "phases.png", "summary.json"):
        assert (out / f).stat().st_size > 0, f
    assert not (out / "table4.md").exists()
    printed = capsys.readouterr().out
    assert "| literal | literal | linear area (LNR-AVR) |" in printed
    assert "| prey-sees-1 | against | linear area (LNR-AVR) |" in printed
    md = (out / "readings.md").read_text()
    assert "## prey-sees-1" in md and "identify distance by 2 spaces" in md
    assert '"prey_sensor_range": 1' in md
    base = json.loads((out / "sweep.json").read_text())["base"]
    assert base == LITERAL
    # each chunk holds its reading's game
    with np.load(out / "chunks" / "prey-sees-1__linear_cp0.6_mp0.03" / "runs_000-001.npz") as z:
        assert json.loads(str(z["config"]))["env"]["prey_sensor_range"] == 1
    rows = list(csv.DictReader((out / "readings.csv").open()))
    assert [r["config"] for r in rows] == ["literal__linear_cp0.6_mp0.03",
                                          "prey-sees-1__linear_cp0.6_mp0.03"]
    assert all(r["paper"] == "52" and r["runs"] == "2" for r in rows)
    # the reading against the literal GA: the difference of the runs' mean final rewards
    with np.load(out / "runs.npz") as z:
        lit, mine = (z[f"{c}/final_reward"] for c in (rows[0]["config"], rows[1]["config"]))
    assert rows[0]["vs_literal"] == "" and float(rows[1]["vs_literal"]) == pytest.approx(
        mine.mean() - lit.mean())
    assert 0 < float(rows[1]["p_holm"]) <= 1
    # the held-out capture is the mean of heldout.csv's runs, which pursuit eval's
    # protocol reproduces for a team
    held = list(csv.DictReader((out / "heldout.csv").open()))
    assert len(held) == 4 and all(h["episodes"] == "20" for h in held)
    for r in rows:
        mine = [float(h["capture_rate"]) for h in held if h["config"] == r["config"]]
        assert float(r["heldout_capture_mean"]) == pytest.approx(np.mean(mine), abs=1e-4)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["readings_defined"]) == set(READINGS)
    # the final reward column is the block statistic the figures use
    with np.load(out / "runs.npz") as z:
        fin = z["literal__linear_cp0.6_mp0.03/final_reward"]
    assert float(rows[0]["reward_mean"]) == pytest.approx(fin.mean(), abs=1e-4)
    # started again: nothing redone; other settings are refused
    before = _chunks(out)
    assert pursuit([*args, "--no-analysis"]) == 0
    after = _chunks(out)
    assert before.keys() == after.keys()
    for k in before:
        for f in before[k]:
            np.testing.assert_array_equal(before[k][f], after[k][f], err_msg=f"{k}:{f}")
    assert args[6:8] == ["--runs", "2"]
    assert pursuit([*args[:7], "3", *args[8:], "--no-analysis"]) == 2


class Killed(Exception):
    pass


def test_killed_readings_sweep_resumes_to_the_same_numbers(tmp_path, monkeypatch):
    spec = SweepSpec(runs=2, generations=30, chunk_runs=2, snapshots=2, checkpoint_every=10,
                     base=LITERAL)
    settings = reading_settings(TWO, "2d")
    ReadingsSweep(tmp_path / "ref", spec, settings).run(progress=False)

    seen = {"n": 0}
    real_update = sweep_mod._Bar.update

    def dying_update(self, n):
        seen["n"] += n
        real_update(self, n)
        if seen["n"] >= 2 * 30 + 2 * 25:  # the first chunk done, the second at generation 25
            raise Killed

    monkeypatch.setattr(sweep_mod._Bar, "update", dying_update)
    monkeypatch.setattr(chunk_mod, "REPORT_EVERY_S", 0.0)
    with pytest.raises(Killed):
        ReadingsSweep(tmp_path / "k", spec, settings).run(progress=True)
    monkeypatch.setattr(sweep_mod._Bar, "update", real_update)
    assert len(list((tmp_path / "k" / "chunks").rglob("*.npz"))) == 1
    ckpt = list((tmp_path / "k" / "checkpoints").glob("*.ckpt.npz"))
    assert len(ckpt) == 1
    with np.load(ckpt[0]) as z:
        assert int(z["generation"]) == 20
    ReadingsSweep(tmp_path / "k", spec, settings).run(progress=False)
    a, b = _chunks(tmp_path / "ref"), _chunks(tmp_path / "k")
    assert a.keys() == b.keys() and len(a) == 2
    for k in a:
        for f in a[k]:
            np.testing.assert_array_equal(a[k][f], b[k][f], err_msg=f"{k}:{f}")


def test_a_chunk_of_another_reading_definition_is_redone(tmp_path, monkeypatch):
    spec = SweepSpec(runs=1, generations=3, chunk_runs=1, snapshots=1, checkpoint_every=0,
                     base=LITERAL)
    settings = reading_settings("prey-sees-1", "2d")
    sw = ReadingsSweep(tmp_path / "s", spec, settings)
    sw.run(progress=False)
    assert all(sw.is_done(t) for t in sw.tasks())
    from evolution.experiments import readings as readings_mod

    changed = readings_mod.Reading("x", {"env": {"prey_sensor_range": 3}}, "x", "against")
    monkeypatch.setitem(readings_mod.READINGS, "prey-sees-1", changed)
    assert not any(ReadingsSweep(tmp_path / "s", spec, settings).is_done(t)
                   for t in ReadingsSweep(tmp_path / "s", spec, settings).tasks())


def test_help_list_and_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        pursuit(["experiment", "readings", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "--readings" in text and "--heldout-episodes" in text and "readings" in text
    assert pursuit(["experiment", "readings", "--list"]) == 0
    listed = capsys.readouterr().out
    assert all(f"{n} [" in listed for n in READINGS)
    for bad, words in (
            (["--readings", "literal,nope"], "unknown readings nope"),
            (["--methods", "3d"], "unknown methods 3d"),
            (["--readings", ","], "--readings is empty"),
            (["--configs", "literal__9d"], "unknown configuration")):
        assert pursuit(["experiment", "readings", "--out", str(tmp_path / "x"), *bad,
                        "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and len(err.splitlines()) == 1, err
    assert pursuit(["experiment", "table4", "--out", str(tmp_path / "y"), "--readings",
                    "literal"]) == 2
    assert "--readings only applies to 'pursuit experiment readings'" in capsys.readouterr().err
    assert pursuit(["experiment", "readings"]) == 2
    assert "--out DIR is required" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_team_evaluation_chunks_are_started_first(tmp_path, monkeypatch):
    # team evaluation costs about 5x a class-evaluated tournament per run-generation
    order = []

    def record(tasks, on_done, executor, workers, progress, address):
        order.extend(t.key.split("/")[0] for t in tasks)

    monkeypatch.setattr(sweep_mod.executors, "run", record)
    spec = SweepSpec(runs=2, generations=3, chunk_runs=1, snapshots=1, checkpoint_every=0,
                     base=LITERAL)
    ReadingsSweep(tmp_path / "s", spec, reading_settings("literal,team-evaluation", "2d")
                  ).run(progress=False)
    assert order == ["team-evaluation__2d_cp0.6_mp0.03"] * 2 + ["literal__2d_cp0.6_mp0.03"] * 2
