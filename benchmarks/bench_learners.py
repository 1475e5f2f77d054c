"""Each learner's default run, once, as one table of its costs (not a timed test).

Every learner of ``pursuit experiment learners`` trains seed 0 at its default budget
(``--tiny``: the tiny one) through the comparison's own task (``pursuit.learners.tasks``):
one numba and one torch thread per process unless ``--threads`` says otherwise, CPU seconds
from the kernel's accounting of the training process, wall seconds, the 1-minute load
average at the start and end of each run, and the counts that do not depend on the hardware
(env steps, agent-steps, gradient updates for RL, training episodes for the GA). Runs go to
``--out`` (default a new temporary folder) and are reused there, so a second call only
prints. Run::

    python benchmarks/bench_learners.py                          # every learner: hours
    python benchmarks/bench_learners.py --learners ga,mappo,ippo
    python benchmarks/bench_learners.py --tiny                   # the pipeline, in minutes
    python benchmarks/bench_learners.py --out results/learners --episodes 1000 \
        --curve-episodes 200 --report       # the seed-0 runs of a comparison sweep, as they are

CPU seconds grow with the load (docs/baselines.md, "Costs"): read them beside the load
columns, and compare rows run under similar load.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from pursuit.learners.catalog import BY_NAME, learner  # noqa: E402
from pursuit.learners.sweep import LearnerSweep  # noqa: E402


def _fmt(v: object, digits: int = 0) -> str:
    if v is None:
        return "-"
    return f"{v:,.{digits}f}" if isinstance(v, float) else f"{v:,}"


def main(argv: list[str] | None = None) -> int:
    """Train what is missing, print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--learners", default=",".join(n for n, w in BY_NAME.items() if w.trained),
                   help="comma-separated learners (default: every trained one)")
    p.add_argument("--out", type=Path, default=None, help="runs folder (default: a new temporary one)")
    p.add_argument("--tiny", action="store_true", help="the tiny budgets")
    p.add_argument("--threads", type=int, default=1, help="numba and torch threads (default 1)")
    p.add_argument("--episodes", type=int, default=100,
                   help="held-out episodes per run (default 100: the costs are the point)")
    p.add_argument("--curve-episodes", type=int, default=None,
                   help="episodes per learning-curve point (default 50; 8 with --tiny; a "
                        "comparison sweep's folder: 200)")
    p.add_argument("--report", action="store_true",
                   help="train nothing: the table of the runs already finished in --out")
    a = p.parse_args(argv)
    try:
        plan = [(learner(n.strip()), 0) for n in a.learners.split(",") if n.strip()]
    except ValueError as exc:
        print(f"bench_learners: error: {exc}", file=sys.stderr)
        return 2
    if a.report and a.out is None:
        print("bench_learners: error: --report reads the runs of --out DIR: give it", file=sys.stderr)
        return 2
    out = a.out or Path(tempfile.mkdtemp(prefix="bench-learners-"))
    curve = a.curve_episodes or (8 if a.tiny else 50)
    sweep = LearnerSweep(out, plan, tiny=a.tiny, episodes=a.episodes, curve_episodes=curve,
                         threads=a.threads)
    if not a.report:
        sweep.run()
    rows = [r["record"] for r in sweep.load()]
    print(f"{platform.machine()}, {os.cpu_count()} CPUs, {'tiny' if a.tiny else 'default'} budgets, "
          f"seed 0; runs in {out}\n")
    print("| learner | training CPU s | training wall s | task CPU s (kernel) | load start / end | "
          "threads (numba, torch) | env steps | agent-steps | gradient updates | GA training episodes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['label']} | {_fmt(r['cpu_seconds'], 1)} | {_fmt(r['wall_seconds'], 1)} | "
              f"{_fmt(r['train_cpu_seconds'] or None, 1)} | {r['load_start']:.2f} / {r['load_end']:.2f} | "
              f"{r['numba_threads']}, {r['torch_threads']} | {_fmt(r['env_steps'])} | "
              f"{_fmt(r['agent_steps'])} | {_fmt(r['gradient_updates'])} | {_fmt(r['evaluations'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
