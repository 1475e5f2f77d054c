"""Throughput of the GA's inner loop and of whole generations, in one table.

Rows:
- inner loop: 20-robot descriptor networks playing on the game's compiled
  step, a batch of 450 runs x 16 tournament classes (7,200 worlds) per call;
  agent-steps/s for several network settings.
- generations/s: one run alone, and 450 runs evolving in lockstep.
- the paper's full program under class evaluation, extrapolated from the
  measured lockstep rates: 20,000 generations x 50 runs x 12 configurations
  (11 tournament configurations at 16 episodes a generation, 1 total
  competition at 20).

    python benchmarks/bench_evolution.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np

from evolution.evaluate import play
from evolution.network import NetworkSpec, decode, random_genomes
from evolution.trainer import Evolution, EvolveConfig
from pursuit_env import rng as PK
from pursuit_env.config import PursuitConfig

AGENT_STEPS_PER_EPISODE = 20 * 20
DATA = Path(__file__).parent / "data"


def timed(fn, seconds: float) -> tuple[int, float]:
    """Call ``fn`` until ``seconds`` have passed; return (calls, elapsed)."""
    fn()  # warm-up (compilation)
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n, dt


def inner_loop(spec: NetworkSpec, worlds: int, seconds: float,
               genomes: np.ndarray | None = None) -> float:
    """Agent-steps/s of ``worlds`` class-evaluation episodes per call (random genomes by default)."""
    env = PursuitConfig()
    g = random_genomes(spec, (worlds,), np.random.default_rng(0)) if genomes is None else genomes
    nets = decode(g, spec, fold_copy=True)
    net_of = np.arange(worlds)[:, None].repeat(env.n_predators, axis=1)
    seeds = iter(range(10**9))

    def call() -> None:
        play(nets, net_of, PK.seed_worlds(next(seeds), worlds, 0), env, spec)

    n, dt = timed(call, seconds)
    return n * worlds * AGENT_STEPS_PER_EPISODE / dt


def evolved_genomes() -> np.ndarray:
    """The shipped evolved population: 3 runs x 20 genomes of 20,000-generation default runs."""
    z = np.load(DATA / "evolved_default_20k.npz")
    return np.unpackbits(z["bits"], axis=1, count=int(z["n_bits"]))


def mutated_copies(genomes: np.ndarray, n: int, spec: NetworkSpec) -> np.ndarray:
    """``n`` distinct genomes: copies of ``genomes`` with the default mutation applied once."""
    rng = np.random.default_rng(0)
    out = genomes[rng.integers(0, len(genomes), n)].copy()
    rows, desc = np.nonzero(rng.random((n, spec.n_descriptors)) < 0.05)
    out[rows, desc * 20 + rng.integers(0, 20, len(rows))] ^= 1
    return out


def generations(method: str, runs: int, seconds: float, start: np.ndarray | None = None,
                threads: int | None = None) -> float:
    """Generations per second of ``runs`` lockstep runs of ``method`` (defaults otherwise).

    ``start``: genomes to start every run's population from (default: random);
    ``threads``: numba threads for the measurement (default: all).
    """
    cfg = EvolveConfig(method=method, generations=1_000_000)
    evo = Evolution(cfg, list(range(runs)))
    if start is not None:
        pop = evo.state.population
        pop[:] = mutated_copies(start, runs * cfg.population, cfg.network).reshape(pop.shape)
    before = numba.get_num_threads()
    numba.set_num_threads(threads or before)
    try:
        n, dt = timed(evo.step, seconds)
    finally:
        numba.set_num_threads(before)
    return n / dt


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short timings")
    a = ap.parse_args()
    sec = 1.0 if a.quick else 4.0
    default = NetworkSpec()
    rows = []
    for label, spec in [
        ("defaults", default),
        ("paper literal (ignore, lowest ties)", NetworkSpec(mapping="ignore", ties="lowest")),
        ("modulo, 100 descriptors", NetworkSpec(mapping="modulo", n_descriptors=100)),
        ("modulo, 400 descriptors", NetworkSpec(mapping="modulo", n_descriptors=400)),
    ]:
        rows.append((f"inner loop, 7,200 worlds: {label}", inner_loop(spec, 7200, sec),
                     "agent-steps/s"))
    evolved = evolved_genomes()
    spec_evolved = NetworkSpec()
    rows.append(("inner loop, 7,200 worlds: evolved default nets (mutated copies)",
                 inner_loop(spec_evolved, 7200, sec,
                            mutated_copies(evolved, 7200, spec_evolved)), "agent-steps/s"))
    g1 = generations("tournament-2d", 1, sec)
    g450 = generations("tournament-2d", 450, sec * 2)
    t450 = generations("total", 450, sec * 2)
    rows.append(("generations/s, 1 run (tournament-2d)", g1, "gen/s"))
    rows.append(("generations/s, 450 runs lockstep (tournament-2d)", g450, "gen/s"))
    rows.append(("generations/s, 450 runs lockstep (total)", t450, "gen/s"))
    rows.append(("  = agent-steps/s in lockstep tournaments", g450 * 450 * 16 * 400,
                 "agent-steps/s"))
    # The full program as `pursuit experiment all --workers 2` runs it: chunks of
    # 10 lockstep runs, one numba thread per worker, two workers.
    # 11 tournament configs + 1 total, 50 runs each, 20,000 generations.
    run_gens = 20_000 * 50
    for label, start in [("random start", None), ("evolved start", evolved)]:
        tc = 10 * generations("tournament-2d", 10, sec, start, threads=1)
        tt = 10 * generations("total", 10, sec, start, threads=1)
        rows.append((f"run-generations/s, 10-run chunk, 1 thread, tournament-2d, {label}", tc,
                     "run-gen/s"))
        rows.append((f"run-generations/s, 10-run chunk, 1 thread, total, {label}", tt,
                     "run-gen/s"))
        seconds = (11 * run_gens / tc + run_gens / tt) / 2
        rows.append((f"paper's full program, 2 workers, {label} speed", seconds / 60,
                     "minutes (extrapolated)"))
    seconds = 11 * run_gens / (g450 * 450) + run_gens / (t450 * 450)
    rows.append(("paper's full program, 450-run lockstep speed", seconds / 60,
                 "minutes (extrapolated)"))
    print("| measurement | value | unit |")
    print("|---|---:|---|")
    for name, v, unit in rows:
        print(f"| {name} | {v:,.1f} | {unit} |")
    target = 10e6
    print(f"\ninner-loop target {target:,.0f} agent-steps/s: "
          f"{'met' if rows[0][1] >= target else 'NOT met'} by the defaults "
          f"({rows[0][1] / target:.2f}x)")


if __name__ == "__main__":
    main()
