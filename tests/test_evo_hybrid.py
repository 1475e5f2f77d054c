"""The hybrid method: tournament-2d through the curriculum, then CMA-ES on the weights."""

import json

import numpy as np
import pytest

from evolution import layout as K
from evolution.network import NetworkSpec, decode, random_genomes
from evolution.run import evolve
from evolution.selection import GAState, Operators, make
from evolution.selection.cmaes import Params, write_weights
from evolution.selection.hybrid import (
    CANDIDATES,
    CMA,
    GA,
    PICK,
    SIGMA0,
    Hybrid,
    read_weights,
    weight_bits,
)
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import main

STAGE = {"generations": 4, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20.0,
         "episodes_per_generation": 1}
TINY = dict(method="hybrid", generations=11, episodes_per_generation=2, final_episodes=2,
            checkpoint_every=3, stages=(STAGE,))
SPEC = NetworkSpec()
#: GA generations after the change of fitness in these tests: generations 0-3 are the
#: curriculum's stage, 4-5 the tournament in the run's game, 6 the pick, 7-10 CMA-ES.
AFTER = 2
PICKED_AT = STAGE["generations"] + AFTER


@pytest.fixture(autouse=True)
def _short_ga_after_change(monkeypatch):
    monkeypatch.setattr(Hybrid, "ga_after_change", AFTER)


def run(c, seeds=(0,), upto=None):
    evo = Evolution(c, list(seeds))
    while evo.generation < (upto or c.generations):
        evo.step()
    return evo


def topology_fields(genomes):
    """The from / to bits of every descriptor, (..., n, 14)."""
    g = genomes.reshape(*genomes.shape[:-1], -1, K.DESCRIPTOR_BITS)
    return g[..., : 2 * K.FIELD_BITS]


# -- the weight fields ----------------------------------------------------------------
def test_weight_fields_read_and_write_round_trip():
    bits = weight_bits(SPEC.n_descriptors)
    g = random_genomes(SPEC, (5,), np.random.default_rng(1))
    w = read_weights(g, bits)
    assert w.shape == (5, 100) and w.min() >= -31 and w.max() <= 31
    # descriptor 0 by hand: sign bit, then 5 magnitude bits, big-endian
    f = g[0, 14:20]
    assert w[0, 0] == (-1 if f[0] else 1) * int("".join(map(str, f[1:])), 2)
    back = write_weights(w.astype(float), g, bits)
    np.testing.assert_array_equal(topology_fields(back), topology_fields(g))
    np.testing.assert_array_equal(read_weights(back, bits), w)
    for k in range(5):  # same network: only a "-0" may be written as "+0"
        np.testing.assert_array_equal(decode(back[k:k + 1], SPEC).matrix(0),
                                      decode(g[k:k + 1], SPEC).matrix(0))
    # one template per run, broadcast over the candidates; values clipped to the field
    x = np.full((5, 3, 100), 40.0)
    out = write_weights(x, g[:, None, :], bits)
    assert out.shape == (5, 3, SPEC.genome_bits)
    assert (read_weights(out, bits) == 31).all()
    np.testing.assert_array_equal(topology_fields(out), np.broadcast_to(
        topology_fields(g)[:, None], topology_fields(out).shape))


def test_cmaes_lazy_gap_is_purecmas_rule():
    p = Params(100, 16)
    assert p.lazy_gap == int(0.5 / ((p.c1 + p.cmu) * 100)) == 6
    assert Params(85, 160).lazy_gap == 1


# -- the phases -------------------------------------------------------------------------
def test_ga_phase_is_tournament_2d_exactly():
    """Through the stage and ``ga_after_change`` generations of the run's own game."""
    hybrid = run(EvolveConfig(**TINY), (5,), upto=PICKED_AT)
    plain = run(EvolveConfig(**{**TINY, "method": "tournament-2d"}), (5,), upto=PICKED_AT)
    np.testing.assert_array_equal(hybrid.state.population, plain.state.population)
    np.testing.assert_array_equal(hybrid.metrics[:, :PICKED_AT], plain.metrics[:, :PICKED_AT])
    assert hybrid.state.extra["hybrid_phase"].tolist() == [PICK]
    assert hybrid.state.extra["hybrid_left"].tolist() == [0]


def test_the_count_starts_at_the_first_change_of_fitness_only():
    sel = make("hybrid", 20, Operators(), SPEC)
    rng = np.random.default_rng(0)
    state = GAState(random_genomes(SPEC, (1, 20), rng), rng.normal(size=(1, 20)),
                    np.array([3], np.uint64), 0)
    for _ in range(3):  # no change of fitness: the tournament throughout
        asked = sel.ask(state)
        sel.tell(state, asked, rng.normal(size=asked.shape))
    assert state.extra["hybrid_left"].tolist() == [-1]
    sel.fitness_changed(state)
    assert state.extra["hybrid_left"].tolist() == [AFTER]
    asked = sel.ask(state)
    sel.tell(state, asked, rng.normal(size=asked.shape))
    sel.fitness_changed(state)  # a second change does not restart the count
    assert state.extra["hybrid_left"].tolist() == [AFTER - 1]
    asked = sel.ask(state)
    sel.tell(state, asked, rng.normal(size=asked.shape))
    assert state.extra["hybrid_phase"].tolist() == [PICK]


def test_pick_then_cmaes_on_the_best_genomes_weights():
    c = EvolveConfig(**TINY)
    evo = run(c, (5,), upto=PICKED_AT)
    before = evo.state.population.copy()
    fit = np.where(np.isnan(evo.state.fitness), -np.inf, evo.state.fitness)
    top = np.argsort(-fit[0], kind="stable")[:CANDIDATES]
    evo.step()  # the pick
    e = evo.state.extra
    assert e["hybrid_phase"].tolist() == [CMA] and evo.cost[PICKED_AT, 0] == CANDIDATES * 2
    base = e["hybrid_base"][0]
    # the base is one of the 16 best genomes of the GA; slot 17 holds it, slot 16 the mean
    assert any(np.array_equal(base, before[0, s]) for s in top)
    np.testing.assert_array_equal(evo.state.population[0, CANDIDATES + 1], base)
    bits = weight_bits(SPEC.n_descriptors)
    np.testing.assert_array_equal(e["cma_mean"][0], read_weights(base, bits))
    assert e["cma_sigma"][0] == SIGMA0
    # its fitness is the best of the 16 in the new game, which slots 0..15 hold, ranked
    f = evo.state.fitness[0, :CANDIDATES]
    assert (np.diff(f) <= 0).all() and evo.state.fitness[0, CANDIDATES + 1] == f[0]
    np.testing.assert_array_equal(evo.state.population[0, 0], base)
    for _ in range(4):
        evo.step()
        pop = evo.state.population[0]
        # every candidate keeps the base's topology; the weights move
        np.testing.assert_array_equal(topology_fields(pop[:CANDIDATES + 2]),
                                      np.broadcast_to(topology_fields(base),
                                                      (CANDIDATES + 2, 100, 14)))
        assert len({pop[k].tobytes() for k in range(CANDIDATES)}) > 1
        np.testing.assert_array_equal(read_weights(pop[CANDIDATES], bits),
                                      np.clip(np.rint(e["cma_mean"][0]), -31, 31))
        assert np.isnan(evo.state.fitness[0, CANDIDATES])
    # the tournament's episode budget, every generation
    assert (evo.cost[:, 0] == np.array([16] * 4 + [32] * 7)).all()
    assert c.episodes_per_generation_played() == 16 * 2
    assert evo.selection.summary(evo.state)["phase"] == "cmaes"


def test_cmaes_phase_climbs_a_synthetic_fitness_from_the_base(monkeypatch):
    """Driven by hand: the search starts at the base's weights and moves toward a target."""
    monkeypatch.setattr(Hybrid, "ga_after_change", 0)  # the pick right after the change
    sel = make("hybrid", 20, Operators(), SPEC)
    rng = np.random.default_rng(3)
    pop = random_genomes(SPEC, (1, 20), rng)
    state = GAState(pop, rng.normal(size=(1, 20)), np.array([7], np.uint64), 0)
    bits = weight_bits(100)
    target = rng.integers(-25, 26, 100).astype(float)

    def fitness(genomes):
        return -np.sum((read_weights(genomes, bits) - target) ** 2, axis=-1).astype(float)

    sel.fitness_changed(state)
    assert state.extra["hybrid_phase"].tolist() == [PICK]
    asked = sel.ask(state)
    assert asked.shape == (1, CANDIDATES)
    sel.tell(state, asked, fitness(state.population[0, asked[0]])[None])
    start = fitness(state.extra["hybrid_base"])[0]
    for _ in range(300):
        asked = sel.ask(state)
        sel.tell(state, asked, fitness(state.population[0, asked[0]])[None])
    end = fitness(state.population[0, CANDIDATES])
    assert end > 0.2 * start, (start, end)
    assert state.generation == 301


# -- determinism ------------------------------------------------------------------------
def test_lockstep_equals_alone():
    c = EvolveConfig(**TINY)
    together, alone = run(c, (3, 4)), run(c, (4,))
    np.testing.assert_array_equal(together.metrics[1], alone.metrics[0])
    np.testing.assert_array_equal(together.state.population[1], alone.state.population[0])
    for k, v in alone.state.extra.items():
        np.testing.assert_array_equal(together.state.extra[k][1], v[0], err_msg=k)


# in the stage, at the change of fitness, in the count, before and after the pick, CMA-ES
@pytest.mark.parametrize("stop", [3, 4, 5, 6, 7, 9])
def test_checkpoint_resumes_bit_exactly(tmp_path, stop):
    c = EvolveConfig(**TINY)
    full = run(c, (7, 8))
    part = run(c, (7, 8), upto=stop)
    part.save_checkpoint(tmp_path / "ck.npz")
    resumed = Evolution(c, [7, 8])
    resumed.load_checkpoint(tmp_path / "ck.npz")
    assert sorted(resumed.state.extra) == sorted(full.state.extra)
    while resumed.generation < c.generations:
        resumed.step()
    np.testing.assert_array_equal(resumed.metrics, full.metrics)
    np.testing.assert_array_equal(resumed.state.population, full.state.population)
    np.testing.assert_array_equal(resumed.state.fitness, full.state.fitness)
    for k, v in full.state.extra.items():
        np.testing.assert_array_equal(resumed.state.extra[k], v, err_msg=k)


def test_interrupted_run_folder_resumes_bit_exactly(tmp_path):
    c = EvolveConfig(**TINY)
    a, b = tmp_path / "full", tmp_path / "part"
    evolve(c, a, progress=False, gif=False, eval_episodes=5)
    evolve(c, b, progress=False, gif=False, eval_episodes=5, stop_after=PICKED_AT)
    evolve(c, b, resume=True, progress=False, gif=False, eval_episodes=5)
    assert (a / "metrics.csv").read_text() == (b / "metrics.csv").read_text()
    np.testing.assert_array_equal(np.load(a / "team.npz")["genomes"],
                                  np.load(b / "team.npz")["genomes"])
    assert json.loads((a / "summary.json").read_text())["method"]["phase"] == "cmaes"


# -- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize("options, message", [
    (dict(population=16), "population must be >= 18 for hybrid"),
    (dict(population=18), "tournament-2d needs a population that forms a torus"),
    (dict(evaluation="team", population=20), "method 'hybrid' needs evaluation 'class'"),
])
def test_bad_input_names_the_field(options, message):
    with pytest.raises(ValueError, match=message):
        EvolveConfig(**{**TINY, **options})


def test_a_checkpoint_with_bad_hybrid_state_is_refused(tmp_path):
    c = EvolveConfig(**TINY)
    evo = run(c, (1, 2), upto=PICKED_AT + 2)
    evo.save_checkpoint(tmp_path / "ck.npz")
    data = dict(np.load(tmp_path / "ck.npz"))
    for key, value, message in [
            ("method_hybrid_phase", np.array([CMA, GA]), "hybrid_phase differs between the runs"),
            ("method_hybrid_phase", np.array([3, 3]), "method_hybrid_phase"),
            ("method_hybrid_left", np.array([5, 5]), "hybrid_left is 5 after the GA phase"),
            ("method_hybrid_base", np.full((2, SPEC.genome_bits), 2, np.uint8),
             "method_hybrid_base")]:
        np.savez(tmp_path / "bad.npz", **{**data, key: value})
        with pytest.raises(ValueError, match=message):
            Evolution(c, [1, 2]).load_checkpoint(tmp_path / "bad.npz")
    del data["method_cma_C"]
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(ValueError, match="missing 'method_cma_C'"):
        Evolution(c, [1, 2]).load_checkpoint(tmp_path / "bad.npz")


def test_cli_hybrid_end_to_end_and_bad_population(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evolve", "--method", "hybrid", "--generations", "6", "--curriculum",
                 "encircle", "--out", str(out), "--no-progress", "--no-gif",
                 "--final-episodes", "2", "--eval-episodes", "5", "--restarts", "1"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "hybrid" and saved["population"] == 20
    capsys.readouterr()
    assert main(["evolve", "--method", "hybrid", "--population", "16", "--out",
                 str(tmp_path / "bad"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "population must be >= 18 for hybrid" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "bad").exists()
