"""Nanoseconds per robot-step of the GA's inner loop, one thread: fresh genomes and a filled cache.

Plays the ``inner`` measurement of ``benchmarks/bench_refactor.py`` (1,600 fresh random
default networks, one 20-robot, 20-step class-evaluation episode each, through
``evolution.evaluate.play``), then the same episodes again through
``run_class_episodes_serial`` on action caches the first pass filled (every code's
mask cached: what is left is the game, sensing and the cache). Each figure is the
least CPU time (``time.process_time``) of ``--calls`` calls, divided by the 640,000
robot-steps of a call. ``--cached-genomes K`` plays the filled-cache figure over the
first ``K`` genomes only, in turn (genome 0's episode, genome 1's, ..., then again), as
many rounds as make 1,600 episodes: each genome's 1,024-slot cache row (2 KiB for the
default 16-bit codes, as in a run's network store), and where the K rows live (L2 or
beyond) shows in that figure. Run with
``NUMBA_NUM_THREADS=1``::

    NUMBA_NUM_THREADS=1 python benchmarks/bench_robot_step.py --calls 10
    NUMBA_NUM_THREADS=1 python benchmarks/bench_robot_step.py --calls 10 --cached-genomes 25
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    """Print the two figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=10, help="calls per figure (the least is kept)")
    ap.add_argument("--cached-genomes", type=int, default=1600,
                    help="genomes whose filled caches the second figure plays (1..1600)")
    a = ap.parse_args()
    calls, k_genomes = a.calls, a.cached_genomes
    if not 1 <= k_genomes <= 1600:
        ap.error(f"--cached-genomes must be in 1..1600, got {k_genomes}")
    from evolution import episodes as K
    from evolution.decision import CACHE_SIZE, cache_dtype
    from evolution.evaluate import _empty_batch, play
    from evolution.network import NetworkSpec, brain, decode, random_genomes
    from pursuit_env import kernels as PK
    from pursuit_env.config import PursuitConfig
    from pursuit_env.rng import seed_worlds

    spec, env, n_worlds = NetworkSpec(), PursuitConfig(), 1600
    nets = decode(random_genomes(spec, (n_worlds,), np.random.default_rng(0)), spec, fold_copy=True)
    net_of = np.arange(n_worlds)[:, None].repeat(env.n_predators, axis=1)
    steps = n_worlds * env.n_predators * env.max_cycles

    def least(fn) -> float:  # noqa: ANN001
        fn()  # compile and warm up
        best = float("inf")
        for k in range(calls):
            t0 = time.process_time()
            fn(k)
            best = min(best, time.process_time() - t0)
        return best / steps * 1e9

    fresh = least(lambda k=0: play(nets, net_of, seed_worlds(k, n_worlds, 0), env, spec))
    # The first k genomes in turn, round after round to 1,600 worlds (each its own
    # episode, on its genome's filled cache row).
    reps = n_worlds // k_genomes
    sub = np.tile(net_of[:k_genomes], (reps, 1))
    cache = np.full((n_worlds, CACHE_SIZE), -1, cache_dtype(env.n_sensor_bits))  # the store's rows
    lineup = K.Lineup(sub, seed_worlds(0, len(sub), 0), np.zeros(sub.shape, np.bool_))
    args = (nets.kernel_view(), brain(spec), PK.rules(env))

    def replay(k: int = 0) -> None:  # least's warm-up call fills the caches
        K.run_class_episodes_serial(1, lineup, *args, _empty_batch(len(sub), env.n_predators), cache)

    cached = least(replay) * n_worlds / len(sub)
    print(f"fresh genomes:  {fresh:.1f} ns per robot-step")
    print(f"filled caches:  {cached:.1f} ns per robot-step ({k_genomes} genomes, "
          f"{k_genomes * cache.itemsize * CACHE_SIZE // 1024} KiB of cache rows)")


if __name__ == "__main__":
    main()
