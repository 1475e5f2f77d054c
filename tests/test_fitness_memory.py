"""Lifetime fitness: tournaments that select on a genome's mean over all its evaluations."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution import selection
from evolution.commands import config_from_args
from evolution.selection import GAState, Operators
from evolution.selection.tournament import COUNT
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import build_parser
from pursuit_env import rng as PK

P, L = 20, 40


def state(n_runs=1, seed=0):
    pop = np.random.default_rng(seed).integers(0, 2, (n_runs, P, L), dtype=np.uint8)
    return GAState(pop, np.full((n_runs, P), np.nan), PK.seed_worlds(seed, n_runs, 0), 0)


def test_two_evaluations_average_and_offspring_start_again():
    sel = selection.make("tournament-2d", P, Operators(), fitness_memory="lifetime")
    s = state()
    asked = sel.ask(s)
    sel.tell(s, asked, np.full((1, 16), 10.0))
    born = sel.last_chosen[0, 2:]  # the two offspring
    # every slot evaluated once; the offspring's slots hold no fitness and no count
    assert set(np.flatnonzero(np.isnan(s.fitness[0]))) >= set(born.tolist())
    assert (s.extra[COUNT][0, born] == 0).all()
    again = sel.ask(s)
    sel.tell(s, again, np.full((1, 16), 20.0))
    twice = [i for i in again[0] if i in set(asked[0].tolist()) - set(born.tolist())
             and i not in sel.last_chosen[0, 2:]]
    assert twice, "some genome met two tournaments"
    np.testing.assert_allclose(s.fitness[0, twice], 15.0)  # (10 + 20) / 2
    assert (s.extra[COUNT][0, twice] == 2).all()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), generations=st.integers(1, 12))
def test_lifetime_fitness_is_the_mean_of_every_evaluation_since_birth(seed, generations):
    sel = selection.make("tournament-random", P, Operators(), fitness_memory="lifetime")
    s = state(n_runs=2, seed=seed % 1000)
    draws = np.random.default_rng(seed)
    history = [[[] for _ in range(P)] for _ in range(2)]  # per run, per slot
    for _ in range(generations):
        asked = sel.ask(s)
        fit = draws.normal(50, 20, (2, 16)).round(3)
        for r in range(2):
            for k, slot in enumerate(asked[r]):
                history[r][slot].append(fit[r, k])
        sel.tell(s, asked, fit)
        for r in range(2):
            for slot in sel.last_chosen[r, 2:]:
                history[r][slot] = []  # a new genome in the slot
    for r in range(2):
        for slot in range(P):
            h = history[r][slot]
            assert s.extra[COUNT][r, slot] == len(h)
            if h:
                np.testing.assert_allclose(s.fitness[r, slot], np.mean(h), rtol=1e-12)
            else:
                assert np.isnan(s.fitness[r, slot])


def test_last_is_the_latest_evaluation_alone():
    sel = selection.make("tournament-2d", P, Operators())
    s = state()
    sel.tell(s, sel.ask(s), np.full((1, 16), 10.0))
    asked = sel.ask(s)
    sel.tell(s, asked, np.full((1, 16), 20.0))
    kept = [i for i in asked[0] if i not in sel.last_chosen[0, 2:]]
    np.testing.assert_allclose(s.fitness[0, kept], 20.0)
    assert COUNT not in s.extra and sel.state_schema(1) == {}


def test_a_new_stage_starts_the_means_again():
    config = EvolveConfig(generations=6, episodes_per_generation=2, fitness_memory="lifetime",
                          stages=({"generations": 3, "capture_bonus": 5.0},))
    evo = Evolution(config)
    for _ in range(3):
        evo.step()
    assert evo.state.extra[COUNT].max() == 3
    evo.step()  # the first generation of the run's own game
    assert evo.state.extra[COUNT].max() == 1


def test_resume_is_bit_exact_with_lifetime_fitness(tmp_path):
    config = EvolveConfig(generations=12, episodes_per_generation=2, fitness_memory="lifetime",
                          stages=({"generations": 5},))
    whole = Evolution(config)
    for _ in range(12):
        whole.step()
    half = Evolution(config)
    for _ in range(7):
        half.step()
    half.save_checkpoint(tmp_path / "c.npz")
    resumed = Evolution(config)
    resumed.load_checkpoint(tmp_path / "c.npz")
    for _ in range(5):
        resumed.step()
    np.testing.assert_array_equal(resumed.state.population, whole.state.population)
    np.testing.assert_array_equal(resumed.state.fitness, whole.state.fitness)
    np.testing.assert_array_equal(resumed.state.extra[COUNT], whole.state.extra[COUNT])


def test_a_checkpoint_without_the_counts_is_refused(tmp_path):
    config = EvolveConfig(generations=4, fitness_memory="lifetime")
    evo = Evolution(config)
    evo.step()
    del evo.state.extra[COUNT]
    evo.save_checkpoint(tmp_path / "c.npz")
    with pytest.raises(ValueError, match="fitness_count"):
        Evolution(config).load_checkpoint(tmp_path / "c.npz")


def test_methods_without_a_slot_memory_refuse_lifetime_by_name():
    for method in ("cmaes", "hybrid", "novelty", "total", "islands", "map-elites"):
        with pytest.raises(ValueError, match=rf"fitness_memory 'lifetime'.*method '{method}'"):
            EvolveConfig(method=method, fitness_memory="lifetime",
                         population=160 if method == "cmaes" else 40)
    with pytest.raises(ValueError, match="fitness_memory must be one of"):
        EvolveConfig(fitness_memory="forever")


def test_cli_default_is_lifetime_paper_and_other_methods_last():
    p = build_parser()
    assert config_from_args(p.parse_args(["evolve"])).fitness_memory == "lifetime"
    assert config_from_args(p.parse_args(["evolve", "--paper"])).fitness_memory == "last"
    for method in ("cmaes", "hybrid", "novelty", "total"):
        c = config_from_args(p.parse_args(["evolve", "--method", method]))
        assert c.fitness_memory == "last", method
    c = config_from_args(p.parse_args(["evolve", "--paper", "--fitness-memory", "lifetime"]))
    assert c.fitness_memory == "lifetime"


def test_help_names_the_defaults_of_the_methods_that_select_on_the_latest_evaluation(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["evolve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    others = "--method cmaes, hybrid, islands, map-elites, novelty, total"
    assert f"(20 with {others})" in text  # --episodes-per-generation
    assert f"(last with {others})" in text  # --fitness-memory
    assert f"(0.0 with {others})" in text  # --capture-bonus
    assert "(600 with --method cmaes; 6000 with --method hybrid, islands" in text  # --generations
    assert "160 with --method cmaes; 40 with --method islands" in text  # --population
