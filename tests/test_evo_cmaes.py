"""CMA-ES over the descriptor network's weights (``--method cmaes``)."""

import json

import numpy as np
import pytest

from evolution import layout as K
from evolution.commands import config_from_args
from evolution.network import NetworkSpec, decode
from evolution.run import evolve
from evolution.selection import GAState, Operators, make
from evolution.selection.cmaes import (
    CMAES_POPULATION,
    FIELD_MAX,
    SIGMA0,
    Params,
    genomes_from_weights,
    topology,
)
from evolution.trainer import Evolution, EvolveConfig
from pursuit.cli import build_parser, main

TINY = dict(method="cmaes", generations=6, episodes_per_generation=2, final_episodes=2,
            checkpoint_every=3)


def run(c, seeds=(0,)):
    evo = Evolution(c, list(seeds))
    while evo.generation < c.generations:
        evo.step()
    return evo


def state_for(spec, n_runs=1, population=20):
    pop = np.zeros((n_runs, population, spec.genome_bits), np.uint8)
    return GAState(pop, np.full((n_runs, population), np.nan),
                   np.arange(1, n_runs + 1, dtype=np.uint64), 0)


def edge_weights(genomes, spec):
    """(G, n) the decoded weight of every topology edge, in weight-field units."""
    edges = topology(spec)
    nets = decode(genomes, spec, fold_copy=True)
    out = np.zeros((len(nets), len(edges)))
    for g in range(len(nets)):
        out[g] = nets.matrix(g)[edges[:, 0], edges[:, 1]] / spec.weight_scale
    return out


# -- the genome -------------------------------------------------------------------
@pytest.mark.parametrize("spec", [NetworkSpec(), NetworkSpec(mapping="ignore", bias=False),
                                  NetworkSpec(mapping="ignore", weight_scale=0.5),
                                  NetworkSpec(n_descriptors=85)])
@pytest.mark.parametrize("fold", [False, True])
def test_weights_round_trip_through_the_genome(spec, fold):
    edges = topology(spec)
    assert len(edges) == (85 if spec.bias else 80)
    assert set(edges[:, 1]) == set(range(K.OUTPUT0, K.BIAS))
    x = np.random.default_rng(0).normal(0, 20, (4, len(edges)))
    x[0, :3] = [100.0, -100.0, 0.4]  # clipped to +-31; rounds to 0
    g = genomes_from_weights(x, spec)
    assert g.shape == (4, spec.genome_bits) and g.dtype == np.uint8
    q = np.clip(np.rint(x), -FIELD_MAX, FIELD_MAX)
    assert q[0, :3].tolist() == [31, -31, 0]
    nets = decode(g, spec, fold_copy=fold)
    for k in range(4):
        want = np.zeros((K.N_NODES, K.N_NODES))
        want[edges[:, 0], edges[:, 1]] = q[k] * spec.weight_scale
        np.testing.assert_array_equal(nets.matrix(k), want)
        assert nets.ptr[k + 1] - nets.ptr[k] == np.count_nonzero(q[k])
    # zero weights: every descriptor is inert
    assert len(decode(genomes_from_weights(np.zeros(len(edges)), spec), spec).src) == 0


def test_topology_must_fit_the_genome():
    with pytest.raises(ValueError, match="n_descriptors must be >= 85"):
        genomes_from_weights(np.zeros(85), NetworkSpec(n_descriptors=84))
    with pytest.raises(ValueError, match="x has 3 weights"):
        genomes_from_weights(np.zeros(3), NetworkSpec())


# -- the strategy -----------------------------------------------------------------
def test_climbs_a_synthetic_fitness_and_keeps_the_mean_in_slot_0():
    spec = NetworkSpec()
    target = np.random.default_rng(5).integers(-20, 21, len(topology(spec))).astype(float)
    sel, state = make("cmaes", 20, Operators(), spec), state_for(spec)

    def fitness(genomes):
        return -np.sum((edge_weights(genomes, spec) - target) ** 2, axis=1)

    start = fitness(genomes_from_weights(np.zeros_like(target), spec))[0]
    for _ in range(150):
        asked = sel.ask(state)
        assert asked.tolist() == [list(range(20))] and np.isnan(state.fitness).all()
        f = fitness(state.population[0])
        sel.tell(state, asked, f[None])
    assert state.generation == 150
    mean = state.extra["cma_mean"][0]
    np.testing.assert_array_equal(state.population[0, 0], genomes_from_weights(mean, spec))
    assert np.isnan(state.fitness[0, 0])
    best = state.fitness[0, 1:]
    assert (np.diff(best) <= 0).all() and best[0] == f.max()
    np.testing.assert_array_equal(fitness(state.population[0, 1:]), best)
    end = fitness(state.population[0, :1])[0]
    assert end > 0.01 * start, (start, end)  # from -sum(target^2) to within a few units
    assert state.extra["cma_sigma"][0] < SIGMA0


def _sphere_generations(ours: bool, target: np.ndarray, tol: float) -> int:
    """Generations until the mean is within ``tol`` of ``target`` (continuous x)."""
    spec = NetworkSpec()
    if not ours:
        cma = pytest.importorskip("cma")
        from threadpoolctl import threadpool_limits

        es = cma.CMAEvolutionStrategy(np.zeros(len(target)), SIGMA0, {
            "popsize": 20, "seed": 3, "CMA_active": False, "verbose": -9, "tolfun": 0,
            "tolx": 0, "tolfunhist": 0, "tolflatfitness": 10**9, "maxiter": 3000})
        with threadpool_limits(1, "blas"):
            while np.sum((es.mean - target) ** 2) > tol and not es.stop():
                xs = es.ask()
                es.tell(xs, [float(np.sum((x - target) ** 2)) for x in xs])
        return es.countiter
    sel, state = make("cmaes", 20, Operators(), spec), state_for(spec)
    while np.sum((state.extra.get("cma_mean", np.zeros((1, 1))) - target) ** 2) > tol:
        asked = sel.ask(state)
        _, x = sel._candidates(state, state.extra["cma_z"])
        sel.tell(state, asked, -np.sum((x - target) ** 2, axis=2))
        assert state.generation < 3000
    return state.generation


def test_converges_on_a_sphere_like_the_cma_package():
    """Both strategies (same lambda, sigma0, no active CMA) need a similar number of
    generations to bring the mean from 0 to within 1e-6 of a point in the box."""
    target = np.random.default_rng(2).uniform(-10, 10, 85)
    ours, theirs = (_sphere_generations(o, target, 1e-6) for o in (True, False))
    assert 0.7 < ours / theirs < 1.4, (ours, theirs)


def test_strategy_constants_are_hansens_defaults():
    p = Params(85, 20)
    assert p.mu == 10 and abs(p.weights.sum() - 1) < 1e-12 and (np.diff(p.weights) < 0).all()
    assert 5.5 < p.mueff < 6.0 and 0 < p.c1 < p.cmu < 0.01 and 0 < p.cs < 1 < p.damps


# -- determinism ------------------------------------------------------------------
def test_lockstep_equals_alone():
    c = EvolveConfig(**TINY)
    together, alone = run(c, (3, 4)), run(c, (4,))
    np.testing.assert_array_equal(together.metrics[1], alone.metrics[0])
    np.testing.assert_array_equal(together.state.population[1], alone.state.population[0])
    for k, v in alone.state.extra.items():
        np.testing.assert_array_equal(together.state.extra[k][1], v[0], err_msg=k)
    assert together.cost[0, 0] == 20 * 2
    assert not np.array_equal(together.state.population[0], together.state.population[1])


def test_checkpoint_resumes_bit_exactly(tmp_path):
    c = EvolveConfig(**TINY)
    full = run(c, (7, 8))
    part = Evolution(c, [7, 8])
    for _ in range(3):
        part.step()
    part.save_checkpoint(tmp_path / "ck.npz")
    resumed = Evolution(c, [7, 8])
    resumed.load_checkpoint(tmp_path / "ck.npz")
    assert sorted(resumed.state.extra) == sorted(full.state.extra)
    while resumed.generation < c.generations:
        resumed.step()
    np.testing.assert_array_equal(resumed.metrics, full.metrics)
    np.testing.assert_array_equal(resumed.state.population, full.state.population)
    for k, v in full.state.extra.items():
        np.testing.assert_array_equal(resumed.state.extra[k], v, err_msg=k)


def test_interrupted_run_folder_resumes_bit_exactly(tmp_path):
    c = EvolveConfig(**TINY)
    a, b = tmp_path / "full", tmp_path / "part"
    evolve(c, a, progress=False, gif=False, eval_episodes=5)
    evolve(c, b, progress=False, gif=False, eval_episodes=5, stop_after=3)
    evolve(c, b, resume=True, progress=False, gif=False, eval_episodes=5)
    assert (a / "metrics.csv").read_text() == (b / "metrics.csv").read_text()
    np.testing.assert_array_equal(np.load(a / "team.npz")["genomes"],
                                  np.load(b / "team.npz")["genomes"])


# -- the command line and bad input -------------------------------------------------
def _episodes(c):
    stages = c.resolved_stages()
    left, total = c.generations, 0
    for st in stages:
        g = left if st is stages[-1] else min(st.generations, left)
        total += g * c.population * st.episodes_per_generation
        left -= g
    return total


def test_cli_defaults_sample_160_at_the_default_episode_budget():
    p = build_parser()
    default = config_from_args(p.parse_args(["evolve"]))
    c = config_from_args(p.parse_args(["evolve", "--method", "cmaes"]))
    assert c.population == CMAES_POPULATION == 160 and c.generations == 600
    assert [st["generations"] for st in c.stages] == [200]
    assert _episodes(c) == 2000 * 16 * 10 + 4000 * 16 * 20 == 1_600_000
    # cmaes keeps the latest-evaluation recipe's budget (6,000 tournaments of 16 at 20
    # episodes after the stage); the default's lifetime fitness plays 10 an evaluation
    assert default.episodes_per_generation_played() == 16 * 10
    own = config_from_args(p.parse_args(["evolve", "--method", "cmaes", "--population", "40",
                                         "--generations", "100"]))
    assert own.population == 40 and own.generations == 100 and own.stages[0]["generations"] == 800


def test_cli_evolve_cmaes_end_to_end(tmp_path):
    out = tmp_path / "run"
    assert main(["evolve", "--method", "cmaes", "--generations", "3", "--out", str(out),
                 "--population", "12", "--no-progress", "--no-gif", "--final-episodes", "2",
                 "--eval-episodes", "5", "--restarts", "1"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "cmaes" and saved["population"] == 12
    assert saved["stages"][0]["generations"] == round(2000 * 16 / 12)
    # all three generations fall in the curriculum's first stage: 10 episodes per candidate
    assert json.loads((out / "summary.json").read_text())["episodes"] == 3 * 12 * 10
    team = np.load(out / "team.npz")["genomes"]
    assert team.shape == (1, NetworkSpec().genome_bits)


@pytest.mark.parametrize("options, message", [
    (dict(population=3), "population must be >= 4 for cmaes"),
    (dict(network=NetworkSpec(n_descriptors=30)), "n_descriptors must be >= 85"),
    (dict(evaluation="team"), "method 'cmaes' needs evaluation 'class'"),
])
def test_bad_input_names_the_field(options, message):
    with pytest.raises(ValueError, match=message):
        EvolveConfig(**{**TINY, **options})


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["evolve", "--method", "cmaes", "--descriptors", "40", "--out",
                 str(tmp_path / "bad"), "--no-progress"]) == 2
    assert "n_descriptors must be >= 85" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
