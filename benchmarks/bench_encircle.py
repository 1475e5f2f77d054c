"""The default ``pursuit evolve`` against its bars: held-out result, wall and CPU time per seed.

For every seed: ``pursuit evolve --seed S --out DIR --no-progress`` (no other
flag: the default curriculum and evaluation), timed as a child process (wall
seconds and the child's CPU seconds), then
``pursuit eval DIR --episodes 1000 --seed 777 --json``. Prints one Markdown row
per seed and checks the bars: capture rate >= 75%, team reward >= 70, no seed
below 5% capture, wall time <= 120 s. Compilation is warmed once before timing
(a tiny run), so the times are those of a run with numba's cache in place.

    python benchmarks/bench_encircle.py [--seeds 0 1 2] [--threads 2] [--out runs/bench]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BARS = {"captured": 0.75, "team_reward": 70.0, "floor_captured": 0.05, "wall_s": 120.0}


def pursuit(args: list[str], env: dict[str, str]) -> tuple[str, float, float]:
    """Run ``pursuit ARGS`` in a child; return (stdout, wall s, child CPU s)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pursuit.cli", *args], env=env, check=True,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return res.stdout, wall, cpu


def main() -> None:
    """Evolve and evaluate every seed; print the table and whether each bar is met."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    p.add_argument("--threads", type=int, default=2, help="NUMBA_NUM_THREADS (cores used)")
    p.add_argument("--out", type=Path, help="folder for the run folders (default: a temp dir)")
    a = p.parse_args()
    env = {**os.environ, "NUMBA_NUM_THREADS": str(a.threads)}
    root = a.out or Path(tempfile.mkdtemp(prefix="bench_encircle_"))
    root.mkdir(parents=True, exist_ok=True)
    pursuit(["evolve", "--generations", "3", "--out", str(root / "warmup"), "--no-progress",
             "--no-gif", "--final-episodes", "2", "--eval-episodes", "5"], env)
    print(f"{a.threads} numba threads, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} at start")
    print("| seed | held-out team reward | capture rate | wall s | CPU s |")
    print("|---:|---:|---:|---:|---:|")
    ok = True
    for s in a.seeds:
        run = root / f"seed{s}"
        _, wall, cpu = pursuit(["evolve", "--seed", str(s), "--out", str(run), "--no-progress"],
                               env)
        out, _, _ = pursuit(["eval", str(run), "--episodes", "1000", "--seed", "777", "--json"],
                            env)
        h = json.loads(out)
        rew, cap = h["team_reward"]["mean"], h["captured"]["mean"]
        print(f"| {s} | {rew:.1f} | {cap:.1%} | {wall:.0f} | {cpu:.0f} |", flush=True)
        ok &= cap >= BARS["captured"] and rew >= BARS["team_reward"] and wall <= BARS["wall_s"]
    print(f"bars (capture >= 75%, reward >= 70, wall <= 120 s on every seed): "
          f"{'met' if ok else 'NOT met'}; load average {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
