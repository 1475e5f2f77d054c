"""``pursuit experiment {fig9,fig10,fig11,table4,table4-mean,readings,all}``: the paper's
experiments as one resumable sweep, then its figures, tables, behaviour phases and robustness.
``table4-mean`` is Table 4's configurations with a 10-episode mean fitness. ``readings`` is
the paper's literal GA (``pursuit evolve --paper``) on Table 4's cp 0.6 / mp 0.03
configurations under each reading of the rules the paper leaves open (``--readings`` picks
some; ``pursuit experiment readings --list`` shows them all, with what the paper's text
says), then a table per reading: final reward against the paper's, held-out capture rate,
behaviour phases.

Example (the full program, see ``docs/experiments.md``)::

    pursuit experiment all --out sweeps/full --workers 2
    pursuit experiment all --out sweeps/full --executor ray --ray-address auto
    pursuit experiment readings --out sweeps/readings --runs 10 --generations 10000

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
from evolution.experiments.readings import DEFAULT_METHODS, METHODS
from pursuit_common.cli_args import int_in
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED


def register(sub: argparse._SubParsersAction, extra: dict[str, str] | None = None) -> None:
    """Register the ``experiment`` subcommand.

    ``extra``: name -> help of experiments with their own parser, registered by a package
    above this one (``pursuit experiment learners`` needs the baselines, which ``evolution``
    does not import); ``pursuit.cli`` hands ``experiment NAME ...`` to them.
    """
    extra = dict(extra or {})
    more = "".join(f"; {k}: {v} (its own flags: pursuit experiment {k} --help)" for k, v in extra.items())
    p = sub.add_parser("experiment", help="run the paper's experiments (Figs. 9-11, Table 4)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("experiment", choices=(*EXPERIMENT_NAMES, *extra),
                   help="which figure's configurations to run (all: the 12 of them; "
                        "readings: Table 4's cp 0.6 / mp 0.03 under each reading of the rules"
                        f"{more})")
    p.add_argument("--runs", type=int_in(1, 100_000), default=50, help="runs per configuration (default 50)")
    p.add_argument("--generations", type=int_in(1, MAX_GENERATIONS), default=20000,
                   help="generations per run (default 20000)")
    p.add_argument("--out", default=None, help="sweep folder (created; reused on restart; "
                                                "required except with --list)")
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
    p.add_argument("--readings", default=None,
                   help="readings only: comma-separated reading names to run (default all; "
                        "see --list)")
    p.add_argument("--methods", default=None,
                   help=f"readings only: comma-separated methods, of {', '.join(METHODS)} "
                        f"(default {','.join(DEFAULT_METHODS)})")
    p.add_argument("--heldout-episodes", type=int_in(1, MAX_EPISODES), default=None,
                   help=f"readings only: held-out episodes per final team for its capture "
                        f"rate (default {HELD_OUT_EPISODES}, seed {HELD_OUT_SEED})")
    p.add_argument("--no-phases", action="store_true",
                   help="readings only: skip the behaviour-phase replays")
    p.add_argument("--list", action="store_true",
                   help="readings only: print every reading (changes, what the paper says) "
                        "and exit")
    p.add_argument("--no-analysis", action="store_true", help="run the sweep only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


EXPERIMENT_NAMES = (*EXPERIMENTS, "readings")
#: Options that only ``pursuit experiment readings`` reads.
READINGS_ONLY = ("readings", "methods", "heldout_episodes", "no_phases", "list")


def _base(path: str | None, under: dict[str, Any] | None = None) -> dict[str, Any]:
    """The sweep's base: the defaults, then ``under`` (an experiment's own base),
    then the fields of ``--base`` (a JSON file or a sweep.json), each merged key by key."""
    from evolution.experiments.readings import merge
    from evolution.trainer import EvolveConfig

    merged = merge(EvolveConfig().to_dict(), under or {})
    if not path:
        return EvolveConfig.from_dict(merged).to_dict()
    from pursuit_common.schema import read_json

    d = read_json(Path(path), f"--base {path}", kind=dict)
    if "base" in d and "runs" in d:  # a sweep.json: continue with that sweep's base
        d = d["base"]
    return EvolveConfig.from_dict(merge(merged, d)).to_dict()


def main(args: argparse.Namespace) -> int:
    """Run (or resume) the sweep, then write every analysis output."""
    from evolution.experiments.sweep import Sweep, SweepSpec, default_chunk_runs

    if args.experiment not in EXPERIMENT_NAMES:  # an extra experiment, typed after a flag
        raise ValueError(f"pursuit experiment {args.experiment} takes its own flags: give them "
                         f"after its name (pursuit experiment {args.experiment} --help)")
    for name in ("runs", "generations", "workers", "threads", "phase_episodes",
                 "robust_episodes", "snapshots"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
    readings = args.experiment == "readings"
    if not readings:
        typed = [f"--{n.replace('_', '-')}" for n in READINGS_ONLY
                 if getattr(args, n) not in (None, False)]
        if typed:
            verb = "applies" if len(typed) == 1 else "apply"
            raise ValueError(f"{', '.join(typed)} only {verb} to 'pursuit experiment readings'")
    elif args.list:
        from evolution.experiments.readings import describe

        print(describe())
        return 0
    if not args.out:
        raise ValueError("--out DIR is required (the sweep folder)")
    only = [c.strip() for c in args.configs.split(",") if c.strip()] if args.configs else None
    if readings:
        from evolution.experiments.readings import LITERAL_BASE, ReadingsSweep, reading_settings

        settings = reading_settings(args.readings, args.methods, only)
        base = _base(args.base, under=LITERAL_BASE)
    else:
        settings = settings_for(args.experiment, only)
        base = {**_base(args.base), **EXPERIMENT_BASE.get(args.experiment, {})}
    spec = SweepSpec(runs=args.runs, generations=args.generations, seed=args.seed,
                     chunk_runs=args.chunk_runs or default_chunk_runs(args.runs),
                     snapshots=args.snapshots, checkpoint_every=args.checkpoint_every,
                     base=base)
    sweep = (ReadingsSweep if readings else Sweep)(args.out, spec, settings)
    from evolution.experiments.sweep import SWEEP_PROGRAM
    from pursuit_common.runfolder import locked

    # One writer per sweep folder: a second sweep on it stops at once, touching nothing;
    # a folder another program or a user wrote is refused untouched.
    with locked(Path(args.out), SWEEP_PROGRAM):
        t0 = time.time()
        facts = sweep.run(executor=args.executor, workers=args.workers, address=args.ray_address,
                          progress=not args.no_progress, threads=args.threads)
        timing = _record_timing(Path(args.out), args, facts, time.time() - t0)
        print(f"sweep: {facts['chunks']} chunks ({facts['chunks_run']} run now) in "
              f"{facts['wall_s_this_call']:.1f} s", file=sys.stderr)
        if args.no_analysis:
            return 0
        if readings:
            return _analyse_readings(sweep, args, timing)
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


def _analyse_readings(sweep: Any, args: argparse.Namespace, timing: dict[str, Any]) -> int:
    from evolution.experiments.readings_analysis import ReadingsAnalysis

    t1 = time.time()
    an = ReadingsAnalysis(sweep, phase_episodes=args.phase_episodes,
                          heldout_episodes=args.heldout_episodes or HELD_OUT_EPISODES)
    an.write_all(timing, phases=not args.no_phases)
    timing["analysis_s"] = time.time() - t1
    _write_timing(Path(args.out), timing)
    print((Path(args.out) / "readings.md").read_text().split("\n## ", 1)[0])
    print(f"wrote {args.out}: curves.csv, runs.npz, heldout.csv, readings.md/.csv, "
          f"{'' if args.no_phases else 'phases.csv/.png, '}summary.json "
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
