"""``pursuit experiment {fig9,fig10,fig11,table4,table4-mean,all}``: the paper's
experiments as one resumable sweep, then its figures, tables, behaviour phases and robustness.
``table4-mean`` is Table 4's configurations with a 10-episode mean fitness.

Example (the full program, see ``docs/experiments.md``)::

    pursuit experiment all --out sweeps/full --workers 2
    pursuit experiment all --out sweeps/full --executor ray --ray-address auto

Started again with the same arguments, a killed sweep skips its finished chunks
and resumes the others from their last checkpoint.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from evolution.bounds import MAX_EPISODES, MAX_EVOLVE_SEED, MAX_GENERATIONS
from evolution.experiments.configs import EXPERIMENT_BASE, EXPERIMENTS, settings_for
from evolution.experiments.executors import EXECUTORS
from pursuit_common.cli_args import int_in


def register(sub: argparse._SubParsersAction) -> None:
    """Register the ``experiment`` subcommand."""
    p = sub.add_parser("experiment", help="run the paper's experiments (Figs. 9-11, Table 4)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("experiment", choices=tuple(EXPERIMENTS),
                   help="which figure's configurations to run (all: the 12 of them)")
    p.add_argument("--runs", type=int_in(1, 100_000), default=50, help="runs per configuration (default 50)")
    p.add_argument("--generations", type=int_in(1, MAX_GENERATIONS), default=20000,
                   help="generations per run (default 20000)")
    p.add_argument("--out", required=True, help="sweep folder (created; reused on restart)")
    p.add_argument("--workers", type=int_in(1, 4096), default=os.cpu_count() or 1,
                   help="worker processes / Ray CPUs (default: all cores)")
    p.add_argument("--threads", type=int_in(1, 4096), default=1,
                   help="numba threads per worker (default 1)")
    p.add_argument("--executor", choices=EXECUTORS, default="local")
    p.add_argument("--ray-address", default=None,
                   help="Ray cluster address for --executor ray (default: a local instance)")
    p.add_argument("--seed", type=int_in(0, MAX_EVOLVE_SEED), default=0,
                   help="sweep seed (run seeds derive from it)")
    p.add_argument("--chunk-runs", type=int_in(1, 100_000), default=None,
                   help="runs per chunk, evolved in lockstep (default: about 10)")
    p.add_argument("--checkpoint-every", type=int_in(0, MAX_GENERATIONS), default=500,
                   help="generations between checkpoints (default 500)")
    p.add_argument("--snapshots", type=int_in(1, 10_000), default=20,
                   help="best-team snapshots per run for the behaviour-phase analysis (default 20)")
    p.add_argument("--base", default=None,
                   help="JSON file of EvolveConfig fields to use instead of the defaults "
                        "(method and operator rates are set per configuration), or a "
                        "sweep.json to reuse that sweep's base")
    p.add_argument("--configs", default=None,
                   help="comma-separated configuration names: run only these")
    p.add_argument("--phase-episodes", type=int_in(1, MAX_EPISODES), default=20,
                   help="episodes replayed per snapshot team (default 20)")
    p.add_argument("--robust-episodes", type=int_in(1, MAX_EPISODES), default=100,
                   help="episodes per number of frozen robots (default 100)")
    p.add_argument("--no-analysis", action="store_true", help="run the sweep only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def _base(path: str | None) -> dict[str, Any]:
    from evolution.trainer import EvolveConfig

    if not path:
        return EvolveConfig().to_dict()
    from pursuit_common.schema import read_json

    d = read_json(Path(path), f"--base {path}", kind=dict)
    if "base" in d and "runs" in d:  # a sweep.json: continue with that sweep's base
        d = d["base"]
    merged = EvolveConfig().to_dict()
    for k, v in d.items():
        if isinstance(v, dict) and isinstance(merged.get(k), dict):
            merged[k] = {**merged[k], **v}
        else:
            merged[k] = v
    return EvolveConfig.from_dict(merged).to_dict()


def main(args: argparse.Namespace) -> int:
    """Run (or resume) the sweep, then write every analysis output."""
    from evolution.experiments.sweep import Sweep, SweepSpec, default_chunk_runs

    for name in ("runs", "generations", "workers", "threads", "phase_episodes",
                 "robust_episodes", "snapshots"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
    only = [c.strip() for c in args.configs.split(",") if c.strip()] if args.configs else None
    settings = settings_for(args.experiment, only)
    spec = SweepSpec(runs=args.runs, generations=args.generations, seed=args.seed,
                     chunk_runs=args.chunk_runs or default_chunk_runs(args.runs),
                     snapshots=args.snapshots, checkpoint_every=args.checkpoint_every,
                     base={**_base(args.base), **EXPERIMENT_BASE.get(args.experiment, {})})
    sweep = Sweep(args.out, spec, settings)
    from evolution.runfolder import locked

    # One writer per sweep folder: a second sweep on it stops at once, touching nothing.
    with locked(Path(args.out), what="sweep"):
        t0 = time.time()
        facts = sweep.run(executor=args.executor, workers=args.workers, address=args.ray_address,
                          progress=not args.no_progress, threads=args.threads)
        timing = _record_timing(Path(args.out), args, facts, time.time() - t0)
        print(f"sweep: {facts['chunks']} chunks ({facts['chunks_run']} run now) in "
              f"{facts['wall_s_this_call']:.1f} s", file=sys.stderr)
        if args.no_analysis:
            return 0
        from evolution.experiments.analysis import Analysis

        t1 = time.time()
        an = Analysis(sweep, phase_episodes=args.phase_episodes,
                      robust_episodes=args.robust_episodes)
        an.write_all(timing, phases=True, robustness=True)
        timing["analysis_s"] = time.time() - t1
        _write_timing(Path(args.out), timing)
        print((Path(args.out) / "table4.md").read_text())
        print(f"wrote {args.out}: curves.csv, runs.npz, {', '.join(an.summary['figures'])}, "
              f"table4.md/.csv, phases.csv/.png, robustness.csv/.png, summary.json "
              f"(analysis {timing['analysis_s']:.1f} s)", file=sys.stderr)
    return 0


def _record_timing(out: Path, args: argparse.Namespace, facts: dict[str, Any], wall: float
                   ) -> dict[str, Any]:
    path = out / "timing.json"
    calls = []
    if path.exists():
        from pursuit_common.schema import read_json

        try:
            calls = read_json(path, kind=dict).get("calls", [])
        except ValueError:
            calls = []
        calls = calls if isinstance(calls, list) else []
    calls.append({"experiment": args.experiment, "executor": args.executor,
                  "workers": args.workers, "threads": args.threads, "sweep_wall_s": wall,
                  "chunks_run": facts["chunks_run"], "chunks": facts["chunks"],
                  "run_generations": facts["run_generations_this_call"],
                  "cpu_count": os.cpu_count(), "started": time.strftime(
                      "%Y-%m-%dT%H:%M:%S", time.localtime(time.time() - wall))})
    timing = {"calls": calls, "sweep_wall_s_total": sum(c["sweep_wall_s"] for c in calls)}
    _write_timing(out, timing)
    return timing


def _write_timing(out: Path, timing: dict[str, Any]) -> None:
    from pursuit_common.atomic import atomic_write_text

    atomic_write_text(out / "timing.json", json.dumps(timing, indent=1) + "\n")
