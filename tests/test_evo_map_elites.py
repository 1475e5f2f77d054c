"""MAP-Elites: the archive by hand, the population it leaves, re-scoring, determinism, the CLI."""

import json
import sys

import numpy as np
import pytest

from evolution.evaluate import Evaluator
from evolution.network import NetworkSpec, random_genomes
from evolution.run import evolve
from evolution.selection import GAState, Operators, make
from evolution.selection.map_elites import DIMS, ribs_missing
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main
from pursuit_env.config import PursuitConfig

needs_ribs = pytest.mark.skipif(ribs_missing(), reason="needs the ribs library (the qd extra)")

SMALL = dict(method="map-elites", generations=12, checkpoint_every=5, final_episodes=2,
             network=NetworkSpec(n_descriptors=20))
STAGE = {"generations": 6, "env": {"prey_policy": "random_ties"}, "capture_bonus": 20.0,
         "episodes_per_generation": 2}


def cfg(**kw):
    return EvolveConfig(**{**SMALL, **kw})


def run(c, seeds=(0,)):
    evo = Evolution(c, list(seeds))
    while evo.generation < c.generations:
        evo.step()
    return evo


def genomes(*values, length=40):
    """One run of genomes, genome i all ``values[i]`` (so each is recognisable)."""
    return np.array([[np.full(length, v, np.uint8) for v in values]])


def cell(capture_bin, adjacent_bin):
    return capture_bin * DIMS[1] + adjacent_bin


def state_of(pop):
    return GAState(pop, np.full(pop.shape[:2], np.nan), np.array([7], np.uint64), 0)


def tell(sel, state, values, fitness, measures):
    state.population[0] = genomes(*values, length=state.population.shape[2])[0]
    asked = np.arange(len(values))[None]
    sel.tell(state, asked, np.array([fitness], float), np.array([measures], float))


# -- the archive, by hand ---------------------------------------------------------
@needs_ribs
def test_a_better_elite_replaces_a_worse_one_and_distinct_behaviours_fill_distinct_cells():
    sel = make("map-elites", 4, Operators())
    state = state_of(genomes(0, 0, 0, 0))
    # rider (cell 0, 4); a worse rider in the same cell; a part-time captor; a perfect one
    tell(sel, state, [1, 2, 3, 4], [35.0, 30.0, 20.0, 100.0],
         [[0.0, 1.8], [0.05, 1.7], [0.5, 2.5], [1.0, 4.0]])
    x = state.extra
    assert sorted(np.flatnonzero(~np.isnan(x["archive_objective"][0]))) == [
        cell(0, 4), cell(5, 6), cell(9, 9)]
    assert (x["archive_solution"][0, cell(0, 4)] == 1).all()  # the better rider kept
    assert x["archive_objective"][0, cell(0, 4)] == 35.0
    np.testing.assert_array_equal(x["archive_measures"][0, cell(0, 4)], [0.0, 1.8])
    # the population: the best elites by fitness, cycled while fewer than P cells are filled
    assert state.population[0, :, 0].tolist() == [4, 1, 3, 4]
    assert state.fitness[0].tolist() == [100.0, 35.0, 20.0, 100.0]

    # a better rider replaces the old one; a worse captor and an equal perfect team do
    # not replace theirs (strictly better only); a new behaviour opens a cell
    tell(sel, state, [5, 6, 7, 8], [40.0, 19.0, 5.0, 100.0],
         [[0.0, 1.9], [0.55, 2.7], [0.2, 0.3], [1.0, 3.99]])
    obj = x["archive_objective"][0]
    assert sorted(np.flatnonzero(~np.isnan(obj))) == [cell(0, 4), cell(2, 0), cell(5, 6),
                                                      cell(9, 9)]
    assert [int(x["archive_solution"][0, c, 0]) for c in (cell(0, 4), cell(2, 0), cell(5, 6),
                                                          cell(9, 9))] == [5, 7, 3, 4]
    assert obj[cell(0, 4)] == 40.0 and obj[cell(5, 6)] == 20.0
    assert state.population[0, :, 0].tolist() == [4, 5, 3, 7]
    assert state.fitness[0].tolist() == [100.0, 40.0, 20.0, 5.0]
    assert state.generation == 2
    s = sel.summary(state)
    assert s["elites"] == [4] and s["coverage"] == [0.04] and s["qd_score"] == [165.0]


@needs_ribs
def test_the_archive_rebuilt_from_extra_is_the_same_archive():
    sel = make("map-elites", 4, Operators())
    state = state_of(genomes(0, 0, 0, 0))
    tell(sel, state, [1, 2, 3, 4], [35.0, 30.0, 20.0, 100.0],
         [[0.0, 1.8], [0.05, 1.7], [0.5, 2.5], [1.0, 4.0]])
    tell(sel, state, [5, 6, 7, 8], [40.0, 19.0, 5.0, 100.0],
         [[0.0, 1.9], [0.55, 2.7], [0.2, 0.3], [1.0, 3.99]])
    copy = GAState(state.population.copy(), state.fitness.copy(), state.rng.copy(),
                   state.generation, {k: v.copy() for k, v in state.extra.items()})
    live, rebuilt = sel.archives(state)[0], make("map-elites", 4, Operators()).archives(copy)[0]
    a, b = live.data(), rebuilt.data()
    order_a, order_b = np.argsort(a["index"]), np.argsort(b["index"])
    for k in ("index", "solution", "objective", "measures", "threshold"):
        np.testing.assert_array_equal(a[k][order_a], b[k][order_b])
    assert live.stats == rebuilt.stats


@needs_ribs
def test_ask_breeds_children_of_elites_after_the_first_generation():
    sel = make("map-elites", 4, Operators(crossover_rate=0.0, mutation_rate=0.0))
    state = state_of(genomes(1, 2, 3, 4))
    asked = sel.ask(state)  # empty archive: the initial population as it is
    assert asked.tolist() == [[0, 1, 2, 3]] and state.population[0, :, 0].tolist() == [1, 2, 3, 4]
    tell(sel, state, [1, 2, 3, 4], [1.0, 2.0, 3.0, 4.0],
         [[0.0, 0.1], [0.0, 0.1], [0.0, 0.1], [0.9, 0.1]])  # two cells: genomes 3 and 4
    rng_before = state.rng.copy()
    sel.ask(state)
    assert set(state.population[0, :, 0].tolist()) <= {3, 4}  # copies of elites only
    assert state.rng[0] != rng_before[0]  # parents drawn from the run's own generator
    sel2 = make("map-elites", 4, Operators())
    state2 = state_of(genomes(0, 0, 0, 0))
    state2.rng[0] = 0  # a draw with crossovers (seed 7 happens to copy both pairs)
    tell(sel2, state2, [1, 0, 1, 0], [1.0, 2.0, 3.0, 4.0],
         [[0.0, 0.1], [0.5, 0.1], [0.0, 2.0], [0.9, 2.0]])
    sel2.ask(state2)  # crossover and mutation make new genomes
    assert any(0 < g.sum() < g.size for g in state2.population[0])


@needs_ribs
def test_a_new_stage_rescores_the_elites_best_first():
    sel = make("map-elites", 2, Operators(crossover_rate=0.0, mutation_rate=0.0))
    state = state_of(genomes(0, 0))
    tell(sel, state, [1, 2], [10.0, 30.0], [[0.0, 0.1], [0.5, 0.1]])
    tell(sel, state, [3, 4], [20.0, 5.0], [[0.0, 2.0], [0.9, 2.0]])
    sel.fitness_changed(state)
    x = state.extra
    assert np.isnan(x["archive_objective"]).all() and len(sel.archives(state)[0]) == 0
    assert x["queue_size"].tolist() == [4] and x["queue_solution"][0, :4, 0].tolist() == [2, 3, 1, 4]
    sel.ask(state)
    assert state.population[0, :, 0].tolist() == [2, 3]
    sel.tell(state, np.array([[0, 1]]), np.array([[1.0, 2.0]]), np.array([[[0.0, 0.0], [0.0, 0.0]]]))
    assert x["queue_next"].tolist() == [2]
    sel.ask(state)
    assert state.population[0, :, 0].tolist() == [1, 4]
    sel.tell(state, np.array([[0, 1]]), np.array([[7.0, 0.5]]), np.array([[[0.0, 0.0], [0.2, 0.0]]]))
    # re-scored in their new cells: 1 beat 2 and 3 in cell 0, 4 opened cell (2, 0)
    assert state.population[0, :, 0].tolist() == [1, 4] and state.fitness[0].tolist() == [7.0, 0.5]
    sel.ask(state)  # queue done: children of the new archive
    assert set(state.population[0, :, 0].tolist()) <= {1, 4}


@needs_ribs
def test_a_reevaluated_elite_becomes_the_mean_of_its_evaluations_and_may_move():
    sel = make("map-elites", 4, Operators(crossover_rate=0.0, mutation_rate=0.0))
    assert sel.reevaluations() == 1
    state = state_of(genomes(0, 0, 0, 0))
    tell(sel, state, [1, 2, 3, 4], [40.0, 10.0, 20.0, 5.0],
         [[0.0, 1.8], [0.5, 0.1], [0.3, 2.5], [0.9, 0.1]])
    sel.ask(state)  # slot 0: the fittest of the elites evaluated once; then children
    assert state.population[0, 0, 0] == 1
    # its second evaluation is poorer and less adjacent: the mean (30; 0, 1.0) moves it
    # from cell (0, 4) to (0, 2); the children (copies, scored 1) replace nobody
    sel.tell(state, np.arange(4)[None], np.array([[20.0, 1.0, 1.0, 1.0]]),
             np.array([[[0.0, 0.2], [0.9, 0.1], [0.9, 0.1], [0.9, 0.1]]]))
    x = state.extra
    assert np.isnan(x["archive_objective"][0, cell(0, 4)])
    assert x["archive_objective"][0, cell(0, 2)] == 30.0
    assert x["archive_evaluations"][0, cell(0, 2)] == 2
    np.testing.assert_allclose(x["archive_measures"][0, cell(0, 2)], [0.0, 1.0])
    assert (x["archive_solution"][0, cell(0, 2)] == 1).all()
    assert x["archive_evaluations"][0, cell(9, 0)] == 1  # genome 4 kept its cell
    assert sel.summary(state)["mean_evaluations"] == [1.25]
    sel.ask(state)  # next: the fittest of those evaluated once, genome 3
    assert state.population[0, 0, 0] == 3


def test_the_behaviour_holds_the_mean_number_of_robots_adjacent():
    """With no EAT reward a team's reward is its robot-steps adjacent to the prey."""
    spec = NetworkSpec(n_descriptors=20)
    pop = random_genomes(spec, (2, 6), np.random.default_rng(3))
    asked = np.tile(np.arange(6), (2, 1))
    env = PursuitConfig(reward_eat=0.0, max_cycles=15)
    b = Evaluator(env, spec, "class", 3)(pop, asked, np.array([1, 2])).behaviour
    assert b.shape == (2, 6, 3)
    np.testing.assert_allclose(b[:, :, 0], b[:, :, 2] * 15)
    b = Evaluator(PursuitConfig(end_on_capture=True), spec, "class", 3)(
        pop, asked, np.array([1, 2])).behaviour
    assert (b[:, :, 2] >= 0).all() and (b[:, :, 2] <= 4).all()


# -- whole runs -------------------------------------------------------------------
@needs_ribs
def test_lockstep_equals_alone_and_the_population_is_the_archive_best():
    c = cfg(stages=(STAGE,))
    together, alone = run(c, (3, 4)), run(c, (4,))
    np.testing.assert_array_equal(together.metrics[1], alone.metrics[0])
    np.testing.assert_array_equal(together.state.population[1], alone.state.population[0])
    for k, v in alone.state.extra.items():
        np.testing.assert_array_equal(together.state.extra[k][1], v[0])
    x = alone.state.extra
    obj = x["archive_objective"][0]
    best = np.sort(obj[~np.isnan(obj)])[::-1][:c.population]
    np.testing.assert_array_equal(alone.state.fitness[0, :len(best)], best)
    for j, f in enumerate(alone.state.fitness[0]):  # every slot holds the elite of its fitness
        assert any((x["archive_solution"][0, k] == alone.state.population[0, j]).all()
                   for k in np.flatnonzero(obj == f))
    assert together.cost[0, 0] == 20 * 2  # P genomes a generation


@needs_ribs
def test_checkpoint_resume_is_bit_exact_also_in_the_middle_of_rescoring(tmp_path):
    c = cfg(population=2, generations=36, stages=({**STAGE, "generations": 30},))
    part = Evolution(c, [0])
    while part.generation < 31:  # generation 30 re-scores the best 2 elites of stage 0
        part.step()
    x = part.state.extra
    assert 0 < x["queue_next"][0] < x["queue_size"][0]  # stopped half way through the queue
    part.save_checkpoint(tmp_path / "ck.npz")
    resumed = Evolution(c, [0])
    resumed.load_checkpoint(tmp_path / "ck.npz")
    while resumed.generation < c.generations:
        resumed.step()
    full = run(c, (0,))
    np.testing.assert_array_equal(resumed.metrics, full.metrics)
    np.testing.assert_array_equal(resumed.state.population, full.state.population)
    np.testing.assert_array_equal(resumed.state.rng, full.state.rng)
    for k, v in full.state.extra.items():
        np.testing.assert_array_equal(resumed.state.extra[k], v)


@needs_ribs
def test_evolve_resumes_bit_exactly(tmp_path):
    c = cfg(stages=(STAGE,))
    full, part = tmp_path / "full", tmp_path / "part"
    evolve(c, full, progress=False, gif=False, eval_episodes=5)
    evolve(c, part, progress=False, gif=False, eval_episodes=5, stop_after=5)
    evolve(c, part, resume=True, progress=False, gif=False, eval_episodes=5)
    assert (full / "metrics.csv").read_text() == (part / "metrics.csv").read_text()
    np.testing.assert_array_equal(np.load(full / "team.npz")["genomes"],
                                  np.load(part / "team.npz")["genomes"])
    s = json.loads((full / "summary.json").read_text())
    assert s["method"]["elites"][0] >= 1 and 0 < s["method"]["coverage"][0] <= 1


@needs_ribs
def test_cli_evolve_map_elites_end_to_end(tmp_path):
    out = tmp_path / "run"
    assert main(["evolve", "--method", "map-elites", "--generations", "4", "--out", str(out),
                 "--no-progress", "--no-gif", "--descriptors", "20", "--final-episodes", "2",
                 "--eval-episodes", "5", "--restarts", "1"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "map-elites" and saved["population"] == 20
    # all four generations fall in the curriculum's first stage: 20 genomes x 10 episodes
    s = json.loads((out / "summary.json").read_text())
    assert s["episodes"] == 4 * 20 * 10 and s["method"]["dims"] == list(DIMS)


# -- bad input --------------------------------------------------------------------
@needs_ribs
def test_bad_input_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(ValueError, match="needs evaluation 'class'"):
        EvolveConfig(method="map-elites", evaluation="team")
    with pytest.raises(ValueError, match="population must be >= 2"):
        make("map-elites", 1, Operators())
    sel = make("map-elites", 2, Operators())
    state = state_of(genomes(0, 0))
    with pytest.raises(ValueError, match="pass measures or call score"):
        sel.tell(state, np.array([[0, 1]]), np.array([[1.0, 2.0]]))
    with pytest.raises(ValueError, match="measures"):
        sel.tell(state, np.array([[0, 1]]), np.array([[1.0, 2.0]]), np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match="finite"):
        sel.tell(state, np.array([[0, 1]]), np.array([[np.nan, 2.0]]), np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="the state of method 'map-elites'"):
        cfg(network=NetworkSpec(n_descriptors=100_000), restarts=60)
    assert main(["evolve", "--method", "map-elites", "--evaluation", "team", "--out",
                 str(tmp_path / "bad"), "--no-progress"]) == 2
    assert "needs evaluation 'class'" in capsys.readouterr().err


def test_without_ribs_the_method_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ribs", None)
    with pytest.raises(ValueError, match=r"ribs library \(the 'qd' extra\)"):
        EvolveConfig(method="map-elites")
    assert main(["evolve", "--method", "map-elites", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    assert "qd" in capsys.readouterr().err
    EvolveConfig(method="tournament-2d")  # the other methods need no ribs
