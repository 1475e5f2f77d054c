"""What ``pursuit evolve`` tells a user: a run whose own game gets no generations is
warned about, a finished folder's message suggests a command that works, and the
reward plot marks the curriculum's stage changes."""

from __future__ import annotations

import shlex

import numpy as np

from evolution import artifacts, curriculum
from evolution.run import evolve
from evolution.trainer import EvolveConfig
from pursuit.cli import main as pursuit

TINY = ["--grid-size", "7", "--n-predators", "5", "--max-cycles", "6", "--population", "16",
        "--final-episodes", "1", "--eval-episodes", "2", "--no-gif", "--no-progress"]


def test_generations_inside_the_curriculum_warn_in_one_line(tmp_path, capsys):
    assert pursuit(["evolve", "--generations", "3", "--restarts", "1",
                    "--episodes-per-generation", "1", "--out", str(tmp_path / "a"), *TINY]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert err == ["pursuit evolve: warning: --generations 3 ends inside the curriculum (its "
                   "stages take 2000 generations), so the run's own game gets no generations; "
                   "give --generations above 2000 or --curriculum none"]
    assert pursuit(["evolve", "--generations", "3", "--curriculum", "none", "--restarts", "1",
                    "--out", str(tmp_path / "b"), *TINY]) == 0
    assert "warning" not in capsys.readouterr().err


def test_own_game_warning_counts_every_stage():
    stages = ({"generations": 5}, {"generations": 7})
    assert curriculum.own_game_warning(stages, 13) is None
    assert "its stages take 12 generations" in curriculum.own_game_warning(stages, 12)
    assert curriculum.own_game_warning((), 1) is None


def _suggested(message: str) -> list[str]:
    """The ``pursuit evolve ...`` command a message suggests, as argv after ``pursuit``."""
    cmd = message.split("extend it with: ", 1)[1].split(" (any number", 1)[0]
    argv = shlex.split(cmd)
    assert argv[0] == "pursuit"
    return argv[1:]


def test_a_finished_folder_suggests_commands_that_work(tmp_path, capsys):
    out = tmp_path / "run"
    base = ["evolve", "--paper", "--generations", "2", "--out", str(out), *TINY]
    assert pursuit(base) == 0
    capsys.readouterr()
    # Rerunning the same command on the finished folder: one line, and its suggestion runs.
    assert pursuit(base) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "holds a finished run (2 generations)" in err
    assert "or give another --out for a new run" in err
    argv = _suggested(err)
    assert argv[:4] == ["evolve", "--resume", str(out), "--generations"] and int(argv[4]) > 2
    assert pursuit([*argv, "--no-progress", "--no-gif"]) == 0
    capsys.readouterr()
    # A bare --resume of the (now 4-generation) finished run says the same.
    assert pursuit(["evolve", "--resume", str(out), "--no-progress", "--no-gif"]) == 2
    err = capsys.readouterr().err.strip()
    assert "the run is finished at generation 4" in err
    assert pursuit([*_suggested(err), "--no-progress", "--no-gif"]) == 0


def test_stage_marks_of_the_default_curriculum():
    stages = EvolveConfig(stages=curriculum.CURRICULA["encircle"], generations=6000,
                          episodes_per_generation=20).resolved_stages()
    assert curriculum.stage_marks(stages, 6000) == [
        (2000, "the run's own game (prey paper, bonus 0, 20 ep.)")]
    assert curriculum.stage_marks(stages, 300) == []  # the run never leaves the first stage


def test_reward_plot_marks_a_stage_change(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(artifacts, "atomic_savefig", lambda fig, path, **kw: figures.append(fig))
    stages = ({"generations": 2, "env": {"prey_policy": "random_ties"}, "capture_bonus": 5.0,
               "episodes_per_generation": 2},)
    config = EvolveConfig(generations=5, population=16, stages=stages, final_episodes=1,
                          env={"grid_size": 7, "n_predators": 5, "max_cycles": 6})
    evolve(config, tmp_path / "run", progress=False, eval_episodes=2, gif=False)
    ax = figures[-1].axes[0]
    vertical = [ln for ln in ax.lines if np.ptp(ln.get_xdata()) == 0]
    assert [float(ln.get_xdata()[0]) for ln in vertical] == [2.5]
    labels = [t.get_text() for t in ax.texts]
    assert labels == ["from gen. 3: the run's own game (prey paper, bonus 0, 1 ep.)"]


def test_results_without_a_checkpoint_suggest_only_another_folder(tmp_path, capsys):
    out = tmp_path / "run"
    base = ["evolve", "--paper", "--generations", "2", "--out", str(out), *TINY]
    assert pursuit(base) == 0
    (out / "checkpoint.npz").unlink()
    capsys.readouterr()
    assert pursuit(base) == 2
    err = capsys.readouterr().err.strip()
    assert "--resume" not in err and err.endswith("give another --out")


def test_the_last_line_names_every_file_the_run_wrote(tmp_path, capsys):
    out = tmp_path / "run"
    assert pursuit(["evolve", "--paper", "--generations", "2", "--out", str(out), *TINY]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    files = sorted(p.name for p in out.iterdir() if p.is_file() and not p.name.startswith("."))
    assert last.startswith(f"wrote {out}/ (")
    named = last.split("(", 1)[1].rstrip(")").split(", ")
    assert sorted(named) == files
    assert {"summary.json", "checkpoint.npz", "population.npz", "team.npz"} <= set(named)


def test_resume_takes_the_typed_resume_free_flags(tmp_path):
    """``--generations`` and ``--checkpoint-every`` typed with ``--resume`` are the resumed
    run's (the saved configuration keeps every other value)."""
    import json

    out = tmp_path / "run"
    assert pursuit(["evolve", "--generations", "2", "--curriculum", "none", "--restarts", "1",
                    "--checkpoint-every", "1", "--out", str(out), *TINY]) == 0
    assert pursuit(["evolve", "--resume", str(out), "--generations", "4", "--checkpoint-every",
                    "2", "--no-gif", "--no-progress", "--eval-episodes", "2"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert (saved["generations"], saved["checkpoint_every"], saved["population"]) == (4, 2, 16)
    assert json.loads((out / "summary.json").read_text())["generations"] == 4
