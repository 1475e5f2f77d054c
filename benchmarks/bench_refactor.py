"""Two revisions of the toolkit side by side: the env, the GA's inner loop and the
full program, measured in alternating rounds in one run.

Each revision is checked out into a temporary git worktree; every measurement
runs in a fresh process on one numba thread, with ``PYTHONPATH`` pointing at
that revision, old and new alternating, ``--rounds`` times. A measurement is a
fixed, deterministic sequence of calls (the same work in both revisions: their
trajectories are bit-identical), each call timed on the wall clock. Other load
on the machine can only lengthen a call, so for every call the least time over
the rounds is kept, and the work divided by the sum of those least times is the
throughput. The table gives it for both revisions, the ratio new / old, and the
paper's full program extrapolated from the 10-run chunk rates as
``benchmarks/bench_evolution.py`` does (11 tournament configurations + 1 total
competition, 50 runs x 20,000 generations, 2 workers).

    python benchmarks/bench_refactor.py --old d40b7fd [--new HEAD] [--rounds 5] [--scale 1]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

# Runs inside the measured revision: only APIs that both revisions share. Prints
# the work per call and every call's wall time.
PROBE = r'''
import inspect, json, sys, time
import numpy as np
what, scale = sys.argv[1], float(sys.argv[2])
try:
    from pursuit_env.rng import seed_worlds
except ImportError:
    from pursuit_env._kernels import seed_worlds

def timed(fn, calls):
    fn(); fn()  # compile and warm up
    out = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out

if what == "env":
    from pursuit_env import BatchedPursuit
    core = BatchedPursuit()
    state = core.reset(seed=0, n_worlds=1024)
    acts = np.random.default_rng(0).integers(0, 5, (64, 1024, 20))
    # The envs' loop: checked actions once, then the trusted paths on the core's own
    # state (validate=False where the revision has it). One call: a 20-step episode
    # of every world and its auto-reset.
    fast_obs = {"validate": False} if "validate" in inspect.signature(core.observe).parameters else {}
    fast_reset = {"validate": False} if "validate" in inspect.signature(core.reset_done).parameters else {}
    k = [0]
    def call():
        for _ in range(20):
            core.observe(state, **fast_obs)
            core.step(state, acts[k[0] % 64], inplace=True, validate=False)
            k[0] += 1
        core.reset_done(state, state.t >= 20, **fast_reset)
    work, calls = 1024 * 20 * 20, int(60 * scale)
elif what == "inner":
    from evolution.evaluate import play
    from evolution.network import NetworkSpec, decode, random_genomes
    from pursuit_env.config import PursuitConfig
    spec, env = NetworkSpec(), PursuitConfig()
    g = random_genomes(spec, (1600,), np.random.default_rng(0))
    nets = decode(g, spec, fold_copy=True)
    net_of = np.arange(1600)[:, None].repeat(20, axis=1)
    seeds = iter(range(10**9))
    call = lambda: play(nets, net_of, seed_worlds(next(seeds), 1600, 0), env, spec)
    work, calls = 1600 * 400, int(30 * scale)
else:  # chunk-<method>: a 10-run lockstep chunk, one generation a call
    from evolution.trainer import Evolution, EvolveConfig
    evo = Evolution(EvolveConfig(method=what.split("-", 1)[1], generations=10**7), list(range(10)))
    for _ in range(200):  # past the first generations' cold caches
        evo.step()
    call = evo.step
    work, calls = 10, int((300 if "tournament" in what else 150) * scale)
print(json.dumps({"work": work, "times": timed(call, calls)}))
'''

MEASUREMENTS = (
    ("env", "BatchedPursuit observe + step x 20, reset_done (the envs' trusted path), 1,024 worlds",
     "agent-steps/s"),
    ("inner", "GA inner loop, 1,600 class-evaluation episodes a call", "agent-steps/s"),
    ("chunk-tournament-2d", "10-run chunk, tournament-2d", "run-gen/s"),
    ("chunk-total", "10-run chunk, total competition", "run-gen/s"),
)


def checkout(ref: str, where: Path) -> Path:
    """A detached worktree of ``ref`` under ``where``."""
    path = where / ref.replace("/", "_")
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(path), ref],
                   check=True, capture_output=True)
    return path


def measure(tree: Path, what: str, scale: float) -> tuple[int, np.ndarray]:
    """One measurement in a fresh process on ``tree``'s code: work per call, call times."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", PROBE, what, str(scale)], cwd=tree, env=env,
                         check=True, capture_output=True, text=True)
    d = json.loads(out.stdout.strip().splitlines()[-1])
    return int(d["work"]), np.array(d["times"])


def main() -> None:
    """Print the side-by-side table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="git revision of the baseline")
    ap.add_argument("--new", default="HEAD", help="git revision to compare (default HEAD)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--scale", type=float, default=1.0, help="calls per measurement, x")
    a = ap.parse_args()
    least: dict[tuple[str, str], np.ndarray] = {}
    work: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"old": checkout(a.old, Path(tmp)), "new": checkout(a.new, Path(tmp))}
        try:
            for r in range(a.rounds):
                for what, _, _ in MEASUREMENTS:
                    for side in (("old", "new") if r % 2 == 0 else ("new", "old")):
                        work[what], t = measure(trees[side], what, a.scale)
                        key = (side, what)
                        least[key] = t if key not in least else np.minimum(least[key], t)
                        print(f"round {r + 1}: {side:3s} {what}: {work[what] * len(t) / t.sum():,.0f}"
                              f" (this round), {work[what] * len(t) / least[key].sum():,.0f} "
                              f"(least so far)", file=sys.stderr)
        finally:
            for t in trees.values():
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(t)],
                               capture_output=True)
    rate = {k: work[k[1]] * len(v) / v.sum() for k, v in least.items()}
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
          f"; command: python benchmarks/bench_refactor.py --old {a.old} --new {a.new} "
          f"--rounds {a.rounds} --scale {a.scale}")
    print(f"{a.rounds} alternating rounds, one numba thread; each call's least wall time "
          f"over the rounds\n")
    print(f"| measurement | old ({a.old}) | new ({a.new}) | new / old | unit |")
    print("|---|---:|---:|---:|---|")
    for what, label, unit in MEASUREMENTS:
        o, n = rate["old", what], rate["new", what]
        print(f"| {label} | {o:,.0f} | {n:,.0f} | {n / o:.3f} | {unit} |")
    run_gens = 20_000 * 50
    minutes = {s: (11 * run_gens / rate[s, "chunk-tournament-2d"]
                   + run_gens / rate[s, "chunk-total"]) / 2 / 60 for s in ("old", "new")}
    print(f"| paper's full program, 2 workers (extrapolated) | {minutes['old']:.1f} | "
          f"{minutes['new']:.1f} | {minutes['old'] / minutes['new']:.3f} | minutes (ratio: speed) |")


if __name__ == "__main__":
    main()
