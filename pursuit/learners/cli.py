"""``pursuit experiment learners``: every learner x its training seeds as one resumable sweep,
each run scored on the held-out episodes, then the aggregates over runs (rliable).

Examples (docs/baselines.md, "Comparing the learners")::

    pursuit experiment learners --out sweeps/learners --workers 2
    pursuit experiment learners --out sweeps/learners --executor ray --ray-address auto
    pursuit experiment learners --out sweeps/ga --learners greedy,ga --seeds 0,1,2
    pursuit experiment learners --out /tmp/tiny --tiny        # the whole pipeline in minutes
    pursuit experiment learners --out sweeps/learners --report  # the finished runs so far

Started again with the same arguments, a killed sweep redoes no finished run and resumes
unfinished GA and MARL runs from their checkpoints.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pursuit.learners.catalog import BY_NAME, LEARNERS, Learner, learner, train_command
from pursuit_common.cli_args import OneLineParser, UsageError, int_in
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED

PROG = "pursuit experiment learners"
TINY_SEEDS = (0, 1)


def _seeds(text: str) -> list[int]:
    """``0,1,2`` or a range ``0-9`` (or both: ``0-4,10``)."""
    out: list[int] = []
    try:
        for part in (p.strip() for p in text.split(",") if p.strip()):
            lo, sep, hi = part.partition("-")
            out += list(range(int(lo), int(hi) + 1)) if sep else [int(part)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0,1,2 or 0-9, got {text!r}") from None
    if not out or any(s < 0 or s >= 2**32 for s in out) or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"expected distinct seeds in 0..2^32-1, got {text!r}")
    return out


def build_parser() -> argparse.ArgumentParser:
    """The flags of ``pursuit experiment learners``."""
    from evolution.experiments.executors import EXECUTORS

    p = OneLineParser(prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=None,
                   help="sweep folder (created; reused on restart; with --tiny default a new "
                        "temporary folder)")
    p.add_argument("--learners", default=",".join(BY_NAME),
                   help=f"comma-separated learners, in table order (default all: {','.join(BY_NAME)}; "
                        "marl:ALGO adds any algorithm of pursuit baseline train)")
    p.add_argument("--seeds", type=_seeds, default=None,
                   help="training seeds of every trained learner, e.g. 0-9 (default: each "
                        "learner's own count, see --list; 0,1 with --tiny)")
    p.add_argument("--episodes", type=int_in(1, 10_000_000), default=None,
                   help=f"held-out episodes per run (default {HELD_OUT_EPISODES}; 20 with --tiny)")
    p.add_argument("--eval-seed", type=int_in(0, 2**63 - 1), default=HELD_OUT_SEED,
                   help=f"seed of the held-out episodes (default {HELD_OUT_SEED})")
    p.add_argument("--curve-episodes", type=int_in(1, 1_000_000), default=None,
                   help="episodes per GA snapshot on the learning curve (default 200; 8 with --tiny)")
    p.add_argument("--tiny", action="store_true",
                   help="every learner at a tiny budget (seconds each): a test of the whole "
                        "pipeline; its numbers mean nothing")
    p.add_argument("--executor", choices=EXECUTORS, default="local")
    p.add_argument("--ray-address", default=None,
                   help="Ray cluster address for --executor ray (default: a local instance)")
    p.add_argument("--workers", type=int_in(1, 4096), default=1,
                   help="tasks at once: worker processes / Ray CPUs (default 1)")
    p.add_argument("--threads", type=int_in(1, 256), default=1,
                   help="numba and torch threads of every task's processes (default 1)")
    p.add_argument("--reps", type=int_in(10, 1_000_000), default=None,
                   help="bootstrap resamples of the aggregates (default 2000; 200 with --tiny)")
    p.add_argument("--no-analysis", action="store_true", help="run the sweep only")
    p.add_argument("--report", action="store_true",
                   help="train nothing: the tables and aggregates of the plan's finished runs "
                        "(a sweep in progress, or one stopped early; each table says how many "
                        "runs a learner has); a finished run whose record lacks its ring count "
                        "is replayed for it when its folder holds its team")
    p.add_argument("--dry-run", action="store_true", help="print the training commands, run nothing")
    p.add_argument("--list", action="store_true", help="print the learners and their default seeds")
    return p


def plan_of(names: list[str], seeds: list[int] | None, tiny: bool) -> list[tuple[Learner, int]]:
    """``(learner, seed)`` pairs in table order (scripted teams once, seed 0)."""
    plan = []
    for name in names:
        who = learner(name)
        if not who.trained:
            plan.append((who, 0))
        else:
            plan += [(who, s) for s in (seeds or (TINY_SEEDS if tiny else range(who.seeds)))]
    return plan


def _describe() -> str:
    rows = [f"{w.name:22s} {w.label:30s} {w.kind:9s} {w.seeds if w.trained else '-':>5}" for w in LEARNERS]
    return "\n".join([f"{'learner':22s} {'label':30s} {'kind':9s} seeds", *rows])


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the sweep, then write the tables and the aggregates."""
    from pursuit.learners import aggregate
    from pursuit.learners.sweep import LEARNERS_PROGRAM, LearnerSweep
    from pursuit_common.runfolder import locked

    if args.list:
        print(_describe())
        return 0
    if args.out is None and not args.tiny:
        raise UsageError("--out DIR is required (the sweep folder)")
    if args.out is None:  # a tiny sweep's numbers mean nothing: a fresh temporary folder
        import tempfile

        args.out = Path(tempfile.mkdtemp(prefix="learners-tiny-"))
    names = [n.strip() for n in args.learners.split(",") if n.strip()]
    if not names:
        raise UsageError(f"--learners is empty; allowed: {', '.join(BY_NAME)}")
    if len(set(names)) != len(names):
        raise UsageError("--learners: a learner is named twice")
    plan = plan_of(names, args.seeds, args.tiny)
    sweep = LearnerSweep(args.out, plan, tiny=args.tiny,
                         episodes=args.episodes or (20 if args.tiny else HELD_OUT_EPISODES),
                         eval_seed=args.eval_seed,
                         curve_episodes=args.curve_episodes or (8 if args.tiny else 200),
                         threads=args.threads)
    if args.dry_run:
        for t in sweep.tasks():
            done = "done" if sweep.is_done(t) else "todo"
            cmd = (" ".join(train_command(t.learner, t.seed, Path(t.folder), t.tiny))
                   if t.learner.trained else f"(scripted: {t.learner.args[0]})")
            print(f"{t.key} [{done}]: {cmd}")
        return 0
    if args.report and args.no_analysis:
        raise UsageError("--report writes only the analysis; --no-analysis skips it: give one")
    if args.report and not Path(args.out).is_dir():
        raise UsageError(f"--report: no sweep folder {args.out}")
    with locked(Path(args.out), LEARNERS_PROGRAM):
        if args.report:
            done = sum(sweep.is_done(t) for t in sweep.tasks())
            print(f"{PROG}: {len(sweep.tasks())} tasks ({done} finished, none run now)",
                  file=sys.stderr)
        else:
            facts = sweep.run(args.executor, args.workers, args.ray_address)
            print(f"{PROG}: {facts['tasks']} tasks ({facts['tasks_run']} run now)", file=sys.stderr)
        if args.no_analysis:
            return 0
        # Runs recorded before the ring count was part of a record, whose folder holds the team.
        sweep.count_rings(log=lambda text: print(f"{PROG}: {text}", file=sys.stderr))
        results = sweep.load()
        if not results:
            raise UsageError(f"--report: none of the plan's runs is finished in {args.out}")
        sweep.write_tables(results)
        text = aggregate.write_all(results, Path(args.out),
                                   reps=args.reps or (200 if args.tiny else 2000))
    print(text, end="")
    print(f"wrote {args.out}: runs.csv/.md, curves.csv, aggregates.csv/.md, "
          f"probability_of_improvement.csv, performance_profiles.csv/.png, "
          f"sample_efficiency.csv/.png, rings.csv/.md ({len(results)} runs)", file=sys.stderr)
    return 0


def _sigterm_interrupts() -> None:
    """SIGTERM (a scheduler's stop, ``kill``) stops the sweep as Ctrl-C does: the running
    task asks its trainer to checkpoint before the sweep exits (else the trainer would die
    with the sweep and lose the work since its last checkpoint)."""
    import signal
    import threading

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, stop)


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run; user errors are one line on stderr with exit code 2, a failed
    training run one line naming its log with exit code 1."""
    from pursuit.learners.tasks import TrainingFailed

    args = build_parser().parse_args(argv)
    _sigterm_interrupts()
    try:
        return run(args)
    except (UsageError, ValueError, OSError) as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except TrainingFailed as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
