"""Sweep throughput: run-generations per second of one chunk against its size
(runs in lockstep) and numba threads, and the full program's extrapolated wall time.

    python benchmarks/bench_sweep.py [--seconds 5] [--sizes 1,5,10,25] [--threads 1,2]

Each measurement runs in a fresh process (numba's thread count is fixed per
process). The full program is 12 configurations x 50 runs x 20,000 generations.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, time
import numba
numba.set_num_threads({threads})
from evolution.experiments.configs import Setting
from evolution.trainer import Evolution, EvolveConfig
cfg = Setting("{method}", 0.6, 0.03).evolve_config(EvolveConfig(), 100000)
ev = Evolution(cfg, list(range({size})))
for _ in range(3):
    ev.step()
t0, n = time.perf_counter(), 0
while time.perf_counter() - t0 < {seconds}:
    ev.step(); n += 1
dt = time.perf_counter() - t0
print(json.dumps({{"size": {size}, "threads": {threads}, "method": "{method}",
                  "run_gen_per_s": n * {size} / dt}}))
"""


def measure(size: int, threads: int, seconds: float, method: str) -> dict:
    code = CHILD.format(size=size, threads=threads, seconds=seconds, method=method)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--sizes", default="1,5,10,25")
    p.add_argument("--threads", default="1,2")
    p.add_argument("--method", default="tournament-2d")
    a = p.parse_args()
    rows = [measure(s, t, a.seconds, a.method) for t in map(int, a.threads.split(","))
            for s in map(int, a.sizes.split(","))]
    full = 11 * 50 * 20000 + 50 * 20000 * 20 / 16  # total competition costs 20/16 of a tournament
    print("| runs in lockstep | numba threads | run-generations/s | full program, 1 process (h) |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['size']} | {r['threads']} | {r['run_gen_per_s']:.0f} | "
              f"{full / r['run_gen_per_s'] / 3600:.1f} |")


if __name__ == "__main__":
    main()
