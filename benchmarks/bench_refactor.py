"""Two revisions of the toolkit side by side: the env, the GA's inner loop and the
full program, measured in alternating rounds in one run.

Each revision is checked out into a temporary git worktree; every measurement
runs in a fresh process on one numba thread, with ``PYTHONPATH`` pointing at
that revision, old and new alternating, ``--rounds`` times. The table gives the
best round of each (the least disturbed by other load) as CPU-time throughput
(work per CPU second of the measuring process), the ratio new / old, and the
paper's full program extrapolated from the 10-run chunk rates as
``benchmarks/bench_evolution.py`` does (11 tournament configurations + 1 total
competition, 50 runs x 20,000 generations, 2 workers).

    python benchmarks/bench_refactor.py --old d40b7fd [--new HEAD] [--rounds 3] [--seconds 3]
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

ROOT = Path(__file__).resolve().parent.parent

# Runs inside the measured revision: only APIs that both revisions share.
PROBE = r'''
import json, sys, time
import numpy as np
what, seconds = sys.argv[1], float(sys.argv[2])
try:
    from pursuit_env.rng import seed_worlds
except ImportError:
    from pursuit_env._kernels import seed_worlds

def timed(fn):
    fn(); fn()  # compile and warm up
    n, c0 = 0, time.process_time()
    while True:
        fn(); n += 1
        dt = time.process_time() - c0
        if dt >= seconds:
            return n / dt

if what == "env":
    from pursuit_env import BatchedPursuit
    core = BatchedPursuit()
    state = core.reset(seed=0, n_worlds=1024)
    acts = np.random.default_rng(0).integers(0, 5, (64, 1024, 20))
    k = [0]
    import inspect
    # The envs' loop: checked actions once, then the trusted paths on the core's own state
    # (step(validate=False); observe(validate=False) where the revision has it).
    fast = {"validate": False} if "validate" in inspect.signature(core.observe).parameters else {}
    def call():
        core.observe(state, **fast)
        core.step(state, acts[k[0] % 64], inplace=True, validate=False)
        core.reset_done(state, state.t >= 20)
        k[0] += 1
    rate = timed(call) * 1024 * 20
elif what == "inner":
    from evolution.evaluate import play
    from evolution.network import NetworkSpec, decode, random_genomes
    from pursuit_env.config import PursuitConfig
    spec, env = NetworkSpec(), PursuitConfig()
    g = random_genomes(spec, (1600,), np.random.default_rng(0))
    nets = decode(g, spec, fold_copy=True)
    net_of = np.arange(1600)[:, None].repeat(20, axis=1)
    seeds = iter(range(10**9))
    rate = timed(lambda: play(nets, net_of, seed_worlds(next(seeds), 1600, 0), env, spec)) \
        * 1600 * 400
else:  # chunk-<method>: a 10-run lockstep chunk, run-generations per CPU second
    from evolution.trainer import Evolution, EvolveConfig
    evo = Evolution(EvolveConfig(method=what.split("-", 1)[1], generations=10**7), list(range(10)))
    for _ in range(200):  # past the first generations' cold caches
        evo.step()
    rate = timed(evo.step) * 10
print(json.dumps({"rate": rate}))
'''

MEASUREMENTS = (
    ("env", "BatchedPursuit step + observe + reset_done (the envs' trusted path), 1,024 worlds",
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


def measure(tree: Path, what: str, seconds: float) -> float:
    """One measurement in a fresh process on ``tree``'s code."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", PROBE, what, str(seconds)], cwd=tree, env=env,
                         check=True, capture_output=True, text=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["rate"])


def main() -> None:
    """Print the side-by-side table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="git revision of the baseline")
    ap.add_argument("--new", default="HEAD", help="git revision to compare (default HEAD)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=3.0, help="CPU seconds per measurement")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"old": checkout(a.old, Path(tmp)), "new": checkout(a.new, Path(tmp))}
        try:
            best: dict[tuple[str, str], float] = {}
            for r in range(a.rounds):
                for what, _, _ in MEASUREMENTS:
                    for side in (("old", "new") if r % 2 == 0 else ("new", "old")):
                        v = measure(trees[side], what, a.seconds)
                        best[side, what] = max(best.get((side, what), 0.0), v)
                        print(f"round {r + 1}: {side:3s} {what}: {v:,.0f}", file=sys.stderr)
        finally:
            for t in trees.values():
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(t)],
                               capture_output=True)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
          f"; command: python benchmarks/bench_refactor.py --old {a.old} --new {a.new} "
          f"--rounds {a.rounds} --seconds {a.seconds}")
    print(f"best of {a.rounds} alternating rounds, one numba thread, per CPU second\n")
    print(f"| measurement | old ({a.old}) | new ({a.new}) | new / old | unit |")
    print("|---|---:|---:|---:|---|")
    for what, label, unit in MEASUREMENTS:
        o, n = best["old", what], best["new", what]
        print(f"| {label} | {o:,.0f} | {n:,.0f} | {n / o:.3f} | {unit} |")
    run_gens = 20_000 * 50
    minutes = {s: (11 * run_gens / best[s, "chunk-tournament-2d"]
                   + run_gens / best[s, "chunk-total"]) / 2 / 60 for s in ("old", "new")}
    print(f"| paper's full program, 2 workers (extrapolated) | {minutes['old']:.1f} | "
          f"{minutes['new']:.1f} | {minutes['old'] / minutes['new']:.3f} | minutes (ratio: speed) |")


if __name__ == "__main__":
    main()
