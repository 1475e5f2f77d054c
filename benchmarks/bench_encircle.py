"""The default ``pursuit evolve`` against its bars: held-out result, wall and CPU time per seed.

For every seed: ``pursuit evolve --seed S --out DIR --no-progress`` (no other
flag: the default curriculum and evaluation; ``--args`` adds flags), timed as a
child process (wall seconds and the child's CPU seconds), then
``pursuit eval DIR --episodes 1000 --seed 777 --json``. Prints one Markdown row
per seed and checks the bars: capture rate >= 75%, team reward >= 70, no seed
below 5% capture, wall time <= 120 s. Compilation is warmed once before timing
(a tiny run), so the times are those of a run with numba's cache in place.

With ``--old REF`` it compares this tree (*new*) with git revision REF (*old*,
checked out into a temporary detached worktree, removed at the end) side by
side: for every seed the two runs alternate (old first on even positions, new
first on odd ones, so a drift in the machine's load falls on both), each a
fresh process with ``PYTHONPATH`` and the working directory at its own tree and
numba's cache warmed per tree. ``--args`` applies to the new tree only, so a
candidate pipeline can be benched before it is the default (``--both-args``
applies to both, e.g. a shorter run for a smoke test). Both teams are
evaluated by the new tree's ``pursuit eval``. It prints per seed both held-out
results, both CPU seconds and the ratio new / old, then min / median / max over
the seeds, the load average at start and end, and the bars of the comparison:
every new seed >= 75 team reward and >= 80% capture, CPU ratio (total new /
total old) <= 1.0.

    python benchmarks/bench_encircle.py [--seeds 0 1 2] [--threads 2] [--out runs/bench]
    python benchmarks/bench_encircle.py --old 04ea3c9 --args "--method hybrid" --seeds 0 1 2 3 4
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BARS = {"captured": 0.75, "team_reward": 70.0, "floor_captured": 0.05, "wall_s": 120.0}
#: Bars of the side-by-side comparison (``--old``): every new seed, and the CPU ratio.
COMPARE_BARS = {"captured": 0.80, "team_reward": 75.0, "cpu_ratio": 1.0}
ROOT = Path(__file__).resolve().parent.parent


def pursuit(args: list[str], env: dict[str, str], tree: Path = ROOT) -> tuple[str, float, float]:
    """Run ``pursuit ARGS`` from ``tree`` in a child; return (stdout, wall s, child CPU s)."""
    env = {**env, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pursuit.cli", *args], env=env, check=False,
                         capture_output=True, text=True, cwd=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode:
        sys.exit(f"pursuit {' '.join(args)} failed in {tree} (exit {res.returncode}):\n"
                 f"{res.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return res.stdout, wall, cpu


def warm(root: Path, env: dict[str, str], tree: Path, name: str) -> None:
    """A tiny run from ``tree``, so its numba cache is in place before timing.

    Its final pick and held-out evaluation play enough episodes (>= 64 a batch,
    ``evolution.layout.PARALLEL_MIN``) to compile the threaded kernels too.
    """
    pursuit(["evolve", "--generations", "3", "--out", str(root / name), "--no-progress",
             "--no-gif", "--final-episodes", "64", "--eval-episodes", "200"], env, tree)


def held_out(run: Path, env: dict[str, str]) -> tuple[float, float]:
    """(team reward, capture rate) of ``run``'s team on 1,000 held-out episodes (seed 777)."""
    out, _, _ = pursuit(["eval", str(run), "--episodes", "1000", "--seed", "777", "--json"], env)
    h = json.loads(out)
    return h["team_reward"]["mean"], h["captured"]["mean"]


def load() -> str:
    """The 1-, 5- and 15-minute load averages."""
    return " / ".join(f"{v:.1f}" for v in os.getloadavg())


def single(a: argparse.Namespace, env: dict[str, str], root: Path, extra: list[str]) -> None:
    """This tree alone against :data:`BARS`."""
    warm(root, env, ROOT, "warmup")
    print(f"{a.threads} numba threads, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} at start")
    print("| seed | held-out team reward | capture rate | wall s | CPU s |")
    print("|---:|---:|---:|---:|---:|")
    ok = True
    for s in a.seeds:
        run = root / f"seed{s}"
        _, wall, cpu = pursuit(["evolve", "--seed", str(s), "--out", str(run), "--no-progress",
                                *extra], env)
        rew, cap = held_out(run, env)
        print(f"| {s} | {rew:.1f} | {cap:.1%} | {wall:.0f} | {cpu:.0f} |", flush=True)
        ok &= cap >= BARS["captured"] and rew >= BARS["team_reward"] and wall <= BARS["wall_s"]
    print(f"bars (capture >= 75%, reward >= 70, wall <= 120 s on every seed): "
          f"{'met' if ok else 'NOT met'}; load average {os.getloadavg()[0]:.1f} at end")


def compare(a: argparse.Namespace, env: dict[str, str], root: Path, extra: list[str]) -> None:
    """This tree (new) against revision ``a.old``, side by side, seed by seed."""
    old_tree = Path(tempfile.mkdtemp(prefix="bench_encircle_old_")) / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet",
                    str(old_tree), a.old], check=True)
    try:
        start = load()
        both = shlex.split(a.both_args)
        trees = {"old": (old_tree, both), "new": (ROOT, [*both, *extra])}
        for name, (tree, _) in trees.items():
            warm(root, env, tree, f"warmup_{name}")
        head = subprocess.run(["git", "-C", str(old_tree), "rev-parse", "--short", "HEAD"],
                              check=True, capture_output=True, text=True).stdout.strip()
        print(f"old: {a.old} ({head}), default flags; new: this tree, flags "
              f"{' '.join(extra) or '(none)'}; {a.threads} numba threads, {os.cpu_count()} "
              f"CPUs; load average {start} at start")
        print("| seed | old reward | old capture | old CPU s | new reward | new capture "
              "| new CPU s | CPU new/old |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|")
        rows = []
        for i, s in enumerate(a.seeds):
            got = {}
            for name in (("old", "new") if i % 2 == 0 else ("new", "old")):
                tree, flags = trees[name]
                run = root / f"{name}_seed{s}"
                _, _, cpu = pursuit(["evolve", "--seed", str(s), "--out", str(run),
                                     "--no-progress", *flags], env, tree)
                got[name] = (*held_out(run, env), cpu)
            row = (*got["old"], *got["new"], got["new"][2] / got["old"][2])
            rows.append(row)
            print(f"| {s} | {row[0]:.1f} | {row[1]:.1%} | {row[2]:.0f} | {row[3]:.1f} | "
                  f"{row[4]:.1%} | {row[5]:.0f} | {row[6]:.2f} |", flush=True)
        for label, f in (("min", min), ("median", statistics.median), ("max", max)):
            c = [f(r[k] for r in rows) for k in range(7)]
            print(f"| {label} | {c[0]:.1f} | {c[1]:.1%} | {c[2]:.0f} | {c[3]:.1f} | {c[4]:.1%} "
                  f"| {c[5]:.0f} | {c[6]:.2f} |")
        total = sum(r[5] for r in rows) / sum(r[2] for r in rows)
        ok = (all(r[3] >= COMPARE_BARS["team_reward"] and r[4] >= COMPARE_BARS["captured"]
                  for r in rows) and total <= COMPARE_BARS["cpu_ratio"])
        print(f"CPU ratio new / old over all seeds: {total:.2f}; bars (every new seed >= 75 "
              f"reward and >= 80% capture, CPU ratio <= 1.0): {'met' if ok else 'NOT met'}; "
              f"load average {start} at start, {load()} at end")
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_tree)],
                       check=False)
        shutil.rmtree(old_tree.parent, ignore_errors=True)


def main() -> None:
    """Evolve and evaluate every seed; print the table and whether each bar is met."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    p.add_argument("--threads", type=int, default=2, help="NUMBA_NUM_THREADS (cores used)")
    p.add_argument("--out", type=Path, help="folder for the run folders (default: a temp dir)")
    p.add_argument("--old", metavar="REF", help="compare with git revision REF side by side")
    p.add_argument("--args", default="", help="extra flags for this tree's pursuit evolve, "
                                              'one string (e.g. "--method hybrid"; a single '
                                              'flag as --args=--no-gif)')
    p.add_argument("--both-args", default="", help="with --old: extra flags for both trees "
                                                   '(e.g. "--generations 30" for a smoke test)')
    a = p.parse_args()
    env = {**os.environ, "NUMBA_NUM_THREADS": str(a.threads)}
    root = a.out or Path(tempfile.mkdtemp(prefix="bench_encircle_"))
    root.mkdir(parents=True, exist_ok=True)
    extra = shlex.split(a.args)
    (compare if a.old else single)(a, env, root, extra)


if __name__ == "__main__":
    main()
