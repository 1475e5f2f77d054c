"""Search methods: curricula as data, islands, novelty, the cost in the logs, the defaults."""

import json

import numpy as np
import pytest

from evolution import curriculum
from evolution.commands import config_from_args
from evolution.network import NetworkSpec
from evolution.run import evolve
from evolution.selection import GAState, Operators, make
from evolution.selection.islands import ISLAND, migrate
from evolution.selection.novelty import novelty
from evolution.trainer import DEFAULT_RECIPE, Evolution, EvolveConfig
from pursuit.cli import build_parser, main

SMALL = dict(generations=30, checkpoint_every=10, final_episodes=2,
             network=NetworkSpec(n_descriptors=30))
STAGE = {"generations": 8, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20.0,
         "episodes_per_generation": 2}


def cfg(**kw):
    return EvolveConfig(**{**SMALL, **kw})


def run(c, seeds=(0,)):
    evo = Evolution(c, list(seeds))
    while evo.generation < c.generations:
        evo.step()
    return evo


# -- curriculum ---------------------------------------------------------------
def test_stage_schedule_by_generation():
    stages = curriculum.resolve(({"generations": 3, "capture_bonus": 5.0},
                                 {"generations": 2, "game": {"prey_policy": "random_ties"}}),
                                {"max_cycles": 10}, 0.0, 4)
    got = [curriculum.stage_at(stages, g).index for g in range(8)]
    assert got == [0, 0, 0, 1, 1, 2, 2, 2]
    assert stages[0].game == {"max_cycles": 10} and stages[0].capture_bonus == 5.0
    assert stages[1].game == {"max_cycles": 10, "prey_policy": "random_ties"}
    assert stages[1].capture_bonus == 0.0 and stages[1].episodes_per_generation == 4
    assert stages[2].game == {"max_cycles": 10} and stages[2].generations == 0


def test_a_stage_plays_exactly_its_own_settings():
    """The first generations of a curriculum run are those of a run of the stage's
    settings alone; from then on the final phase plays the run's own game."""
    staged = run(cfg(generations=12, episodes_per_generation=3, stages=(STAGE,)))
    alone = run(cfg(generations=8, episodes_per_generation=2, capture_bonus=20.0,
                    env={"prey_policy": "random_ties"}))
    np.testing.assert_array_equal(staged.metrics[0, :8], alone.metrics[0])
    assert staged.cost[:8, 0].tolist() == [16 * 2] * 8
    assert staged.cost[8:, 0].tolist() == [16 * 3] * 4
    assert staged.cost[8:, 1].tolist() == [16 * 3 * 20] * 4
    plain = run(cfg(generations=12, episodes_per_generation=3))
    assert not np.array_equal(staged.metrics[0, 8:], plain.metrics[0, 8:])


@pytest.mark.parametrize("stages, field", [
    ([{"generations": 5, "prey": 1}], "unknown stage key"),
    ([{"generations": -1}], "stages[0].generations"),
    ([{"generations": 5, "capture_bonus": -2}], "stages[0].capture_bonus"),
    ([{"generations": 5, "episodes_per_generation": 0}], "stages[0].episodes_per_generation"),
    ([{"generations": 5}, {"generations": 5, "game": {"prey_policy": "sideways"}}],
     "stages[1].game"),
    ([{"generations": 5, "env": {}, "game": {}}], "gives 'game' twice"),
    ([{"generations": 5, "fraction": 0.5}], "unknown stage key"),
    ("spiral", "curriculum must be one of"),
])
def test_bad_stages_name_the_field(stages, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        cfg(stages=stages)


def test_stages_round_trip_through_json():
    c = cfg(stages=(STAGE,))
    back = EvolveConfig.from_dict(json.loads(json.dumps(c.to_dict())))
    assert back.to_dict() == c.to_dict() and back.stages == c.stages


def test_curriculum_run_resumes_bit_exactly_and_logs_its_cost(tmp_path):
    c = cfg(generations=24, episodes_per_generation=2, stages=(STAGE,))
    full, part = tmp_path / "full", tmp_path / "part"
    evolve(c, full, progress=False, gif=False, eval_episodes=5)
    evolve(c, part, progress=False, gif=False, eval_episodes=5, stop_after=10)
    evolve(c, part, resume=True, progress=False, gif=False, eval_episodes=5)
    assert (full / "metrics.csv").read_text() == (part / "metrics.csv").read_text()
    np.testing.assert_array_equal(np.load(full / "team.npz")["genomes"],
                                  np.load(part / "team.npz")["genomes"])
    lines = (full / "metrics.csv").read_text().splitlines()
    assert lines[0].endswith(",episodes,env_steps")
    assert lines[1].endswith(",32,640") and lines[-1].endswith(",32,640")
    s = json.loads((full / "summary.json").read_text())
    assert s["episodes"] == 24 * 32 and s["env_steps"] == 24 * 640
    assert [st["generations"] for st in s["stages"]] == [8, 16]
    assert s["stages"][0]["game"] == {"prey_policy": "random_ties"}
    assert s["stages"][0]["capture_bonus"] == 20.0 and s["stages"][1]["capture_bonus"] == 0.0


# -- islands --------------------------------------------------------------------
def test_islands_ask_one_tournament_per_island_within_it():
    sel = make("islands", 60, Operators())
    pop = np.zeros((2, 60, 600), np.uint8)
    state = GAState(pop, np.full((2, 60), np.nan), np.array([1, 2], np.uint64), 0)
    asked = sel.ask(state)
    assert asked.shape == (2, 48)
    for i in range(3):
        block = asked[:, 16 * i : 16 * (i + 1)]
        assert ((block >= ISLAND * i) & (block < ISLAND * (i + 1))).all()
        assert all(len(set(row)) == 16 for row in block)


def test_migration_copies_each_best_over_the_next_worst():
    pop = np.arange(40, dtype=np.uint8).reshape(1, 40, 1).repeat(4, axis=2)
    fit = np.full((1, 40), 5.0)
    fit[0, 3], fit[0, 7] = 9.0, np.nan   # island 0: best slot 3, worst slot 7 (never measured)
    fit[0, 25], fit[0, 30] = 8.0, 1.0    # island 1: best slot 25, worst slot 30
    state = GAState(pop, fit, np.zeros(1, np.uint64), 0)
    migrate(state, 2)
    assert (state.population[0, 30] == 3).all() and state.fitness[0, 30] == 9.0
    assert (state.population[0, 7] == 25).all() and state.fitness[0, 7] == 8.0
    assert (state.population[0, 3] == 3).all() and (state.population[0, 25] == 25).all()


def test_islands_bad_population_and_lockstep():
    with pytest.raises(ValueError, match="multiple of 20"):
        cfg(method="islands", population=30)
    c = cfg(method="islands", population=40, generations=6)
    together, alone = run(c, (3, 4)), run(c, (4,))
    np.testing.assert_array_equal(together.metrics[1], alone.metrics[0])
    assert together.cost[0, 0] == 32


# -- novelty --------------------------------------------------------------------
def test_novelty_is_distance_to_nearest_behaviours():
    b = np.array([[[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [3.0, 4.0]]])
    np.testing.assert_allclose(novelty(b, k=1), [[1.0, 1.0, 2.0, 4.0]])
    np.testing.assert_allclose(novelty(b, k=2), [[2.0, 1.5, 2.5, (4 + 20**0.5) / 2]])


def test_novelty_selects_on_more_than_fitness():
    a, b = run(cfg(method="novelty", generations=10)), run(cfg(generations=10))
    assert not np.array_equal(a.state.population, b.state.population)
    with pytest.raises(ValueError, match="novelty"):
        EvolveConfig(method="novelty", evaluation="team")


# -- the command line's defaults --------------------------------------------------
def test_cli_defaults_evolve_with_the_curriculum_and_paper_stays_literal():
    p = build_parser()
    d = config_from_args(p.parse_args(["evolve"]))
    assert d.stages == curriculum.CURRICULA["encircle"]
    assert d.episodes_per_generation == DEFAULT_RECIPE["episodes_per_generation"]
    assert d.generations == DEFAULT_RECIPE["generations"]
    assert d.env == {} and d.capture_bonus == DEFAULT_RECIPE["capture_bonus"] == 3.0
    assert d.method == "tournament-2d" and d.fitness_memory == "lifetime"
    lit = config_from_args(p.parse_args(["evolve", "--paper"]))
    assert lit.stages == () and lit.episodes_per_generation == 1 and lit.generations == 5000
    assert lit.operators.mutation_unit == "bit" and lit.network.ties == "lowest"
    assert lit.capture_bonus == 0.0 and lit.fitness_memory == "last"
    own = config_from_args(p.parse_args(["evolve", "--curriculum", "none",
                                         "--episodes-per-generation", "3", "--method", "islands"]))
    assert own.stages == () and own.episodes_per_generation == 3 and own.population == 40


def test_cli_evolve_islands_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evolve", "--method", "islands", "--generations", "6", "--out", str(out),
                 "--no-progress", "--no-gif", "--descriptors", "20", "--final-episodes", "2",
                 "--eval-episodes", "5", "--episodes-per-generation", "2"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "islands" and saved["population"] == 40
    assert saved["stages"] == [dict(s) for s in curriculum.CURRICULA["encircle"]]
    # all six generations fall in the first stage, which sets 10 episodes per evaluation
    assert json.loads((out / "summary.json").read_text())["episodes"] == 6 * 32 * 10
    assert main(["evolve", "--method", "islands", "--population", "30", "--out",
                 str(tmp_path / "bad"), "--no-progress"]) == 2
    assert "multiple of 20" in capsys.readouterr().err
