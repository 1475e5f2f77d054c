"""``pursuit evolve --snapshot-every``: the best team along the run, the points of a learning curve."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evolution.loop import run_generations
from evolution.network import NetworkSpec
from evolution.restarts import pick
from evolution.run import CLOCK_FILE, SNAPSHOT_DIR, SNAPSHOT_EPISODES, evolve, read_snapshots
from evolution.teams import EvolvedTeam
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main


def cfg(**kw):
    return EvolveConfig(**{**dict(generations=5, population=16, checkpoint_every=2, final_episodes=1,
                                  network=NetworkSpec(n_descriptors=20), restarts=2), **kw})


def test_snapshots_are_the_runs_picks_and_change_nothing(tmp_path):
    config = cfg()
    with_snaps = evolve(config, tmp_path / "a", progress=False, eval_episodes=2, gif=False,
                        snapshot_every=2)
    plain = evolve(config, tmp_path / "b", progress=False, eval_episodes=2, gif=False)
    assert not (tmp_path / "b" / SNAPSHOT_DIR).exists()
    # the same run: snapshot picks consume no GA state
    np.testing.assert_array_equal(with_snaps.metrics, plain.metrics)
    np.testing.assert_array_equal(with_snaps.team.genomes, plain.team.genomes)
    snaps = read_snapshots(tmp_path / "a")
    assert [s["generation"] for s in snaps] == [2, 4, 5]  # every 2 and the last
    per_gen = with_snaps.cost[:, 1]
    for s in snaps:  # the cost of the team so far: both restarts' play
        assert s["env_steps"] == 2 * int(per_gen[: s["generation"]].sum()) and s["restarts"] == 2
        assert s["agent_steps"] == s["env_steps"] * 20
        assert s["pick_episodes"] == SNAPSHOT_EPISODES and s["method"] == config.method
    assert snaps[-1]["env_steps"] == with_snaps.summary["env_steps_all_restarts"]
    assert with_snaps.summary["env_steps_all_restarts"] == 2 * with_snaps.summary["env_steps"]
    cpu = [s["cpu_seconds"] for s in snaps]
    assert cpu == sorted(cpu) and cpu[0] > 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["cpu_seconds"] > 0
    # a snapshot is the pick the run makes at that generation: redo it by hand
    evo = Evolution(config, [0, 1])  # restart seeds of seed 0, two restarts
    run_generations(evo, 2)
    teams, scores = evo.best_teams(evo.final_fitness(SNAPSHOT_EPISODES))
    team = EvolvedTeam.load(snaps[0]["path"])
    np.testing.assert_array_equal(team.genomes, teams[pick(scores)])
    assert team.env == with_snaps.team.env


def test_snapshots_survive_a_resume(tmp_path):
    config = cfg(generations=6)
    whole = evolve(config, tmp_path / "whole", progress=False, eval_episodes=2, gif=False,
                   snapshot_every=2)
    assert whole.team is not None
    out = tmp_path / "cut"
    evolve(config, out, progress=False, eval_episodes=2, gif=False, snapshot_every=2, stop_after=3)
    clock = json.loads((out / SNAPSHOT_DIR / CLOCK_FILE).read_text())
    assert clock["generation"] == 3 and clock["cpu_seconds"] > 0
    assert [s["generation"] for s in read_snapshots(out)] == [2]
    evolve(config, out, resume=True, progress=False, eval_episodes=2, gif=False, snapshot_every=2)
    a, b = read_snapshots(tmp_path / "whole"), read_snapshots(out)
    assert [s["generation"] for s in b] == [2, 4, 6]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(EvolvedTeam.load(x["path"]).genomes,
                                      EvolvedTeam.load(y["path"]).genomes)
        assert x["env_steps"] == y["env_steps"]
    # the clock goes on from the checkpoint's time after the resume
    assert b[1]["cpu_seconds"] >= clock["cpu_seconds"] and b[1]["wall_seconds"] >= clock["wall_seconds"]


def test_cli_snapshot_every_with_resume_and_eval(tmp_path, capsys):
    out = tmp_path / "run"
    tiny = ["--population", "16", "--descriptors", "20", "--final-episodes", "1", "--eval-episodes",
            "1", "--no-gif", "--no-progress", "--curriculum", "none", "--restarts", "1"]
    assert main(["evolve", "--generations", "3", "--snapshot-every", "2", "--out", str(out), *tiny]) == 0
    assert "snapshots/" in capsys.readouterr().out
    assert [s["generation"] for s in read_snapshots(out)] == [2, 3]
    # the flag may be given again with --resume (it changes no result)
    assert main(["evolve", "--resume", str(out), "--generations", "4", "--snapshot-every", "2",
                 "--no-progress", "--no-gif", "--eval-episodes", "1"]) == 0
    assert [s["generation"] for s in read_snapshots(out)] == [2, 3, 4]
    capsys.readouterr()
    assert main(["eval", str(out / SNAPSHOT_DIR / "gen_000004.npz"), "--episodes", "3"]) == 0
    assert "team reward" in capsys.readouterr().out
    with pytest.raises(SystemExit) as bad:  # argparse's one-line error
        main(["evolve", "--snapshot-every", "-1", "--out", str(tmp_path / "x"), *tiny])
    assert bad.value.code == 2 and "--snapshot-every" in capsys.readouterr().err
