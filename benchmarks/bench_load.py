"""Serial vs threaded kernels, on idle CPUs and next to a busy process, as one table.

Each cell is one fresh Python process (OpenMP reads its settings at start-up)
that steps and observes ``BatchedPursuit`` at B = 1024 worlds (the threaded
kernels) for about ``--seconds`` after a warm-up, and reports agent-steps/s
(predator actions per second). Rows: the OpenMP wait policy (``ACTIVE``:
threads spin while they wait, OpenMP's usual behaviour; ``PASSIVE``: they
sleep, what ``pursuit_env`` sets by default, see ``pursuit_env.threads``).
Columns: 1 thread (serial) or all CPUs, alone (no competitor of its own) or with
``--busy`` processes spinning on the CPUs meanwhile.

The "alone" columns are only idle if nothing else runs on the machine: the
table prints the load average at the start so a reader can tell. Run::

    python benchmarks/bench_load.py [--seconds S] [--busy K] [--threads T]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

_WORKER = r"""
import json, os, sys, time
import numpy as np
from pursuit_env import BatchedPursuit
seconds = float(sys.argv[1])
core = BatchedPursuit()
b = 1024
state = core.reset(seed=0, n_worlds=b)
obs = np.empty((b, 20, 32), np.float32)
rng = np.random.default_rng(0)
acts = [rng.integers(0, 5, (b, 20)) for _ in range(8)]
for i in range(20):  # warm-up
    core.step(state, acts[i % 8], inplace=True, validate=False); core.observe(state, obs)
steps, t0, c0 = 0, time.perf_counter(), time.process_time()
while time.perf_counter() - t0 < seconds:
    core.step(state, acts[steps % 8], inplace=True, validate=False)
    core.observe(state, obs)
    steps += 1
    if steps % 20 == 0:
        core.reset_done(state, np.ones(b, bool))
wall = time.perf_counter() - t0
import numba
print(json.dumps({"rate": steps * b * 20 / wall, "layer": numba.threading_layer(),
                  "cpu_per_wall": (time.process_time() - c0) / wall}))
"""


def measure(policy: str, threads: int, busy: int, seconds: float) -> dict:
    """One cell: a fresh process with ``policy`` and ``threads``, next to ``busy`` spinners."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "OMP_WAIT_POLICY": policy, "NUMBA_NUM_THREADS": str(threads),
           "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    try:
        time.sleep(0.2 if busy else 0)
        out = subprocess.run([sys.executable, "-c", _WORKER, str(seconds)], env=env,
                             capture_output=True, text=True, timeout=600, check=True)
    finally:
        for p in spinners:
            p.kill()
            p.wait()
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Print the table (markdown)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="timed seconds per cell")
    ap.add_argument("--busy", type=int, default=os.cpu_count() or 1,
                    help="competing busy processes (default: one per CPU)")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                    help="threads of the threaded columns (default: all CPUs)")
    a = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"CPUs: {os.cpu_count()}, load average at start: {load:.2f}; B = 1024 worlds, "
          f"{a.seconds:g} s a cell; agent-steps/s (millions)\n")
    cols = [(1, 0), (a.threads, 0), (1, a.busy), (a.threads, a.busy)]
    head = " | ".join(f"{t} thread{'s' if t > 1 else ''}, {'alone' if k == 0 else f'{k} busy'}"
                      for t, k in cols)
    print(f"| wait policy | {head} |")
    print("|---" * (len(cols) + 1) + "|")
    for policy in ("ACTIVE", "PASSIVE"):
        cells = [measure(policy, t, k, a.seconds) for t, k in cols]
        print(f"| {policy} ({cells[-1]['layer']}) | "
              + " | ".join(f"{c['rate'] / 1e6:.2f}" for c in cells) + " |", flush=True)


if __name__ == "__main__":
    main()
