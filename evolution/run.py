"""``evolve``: one evolution run with its output folder (the API behind ``pursuit evolve``).

The folder holds ``config.json`` (enough to rerun), ``metrics.csv`` (one row a
generation), ``checkpoint.npz`` (written atomically every ``checkpoint_every``
generations), and at the end ``population.npz``, ``team.npz`` (the best team),
``summary.json``, ``reward.png`` and ``best_episode.gif``. With
``config.restarts`` R > 1 the folder holds R runs evolved in lockstep
(:mod:`evolution.restarts`): ``metrics.csv`` logs the mean over the restarts
of each column, and the team, ``population.npz`` and the GIF are those of the
restart picked by held-out fitness. With ``snapshot_every`` the folder also
keeps the run's best team every so many generations (``snapshots/``, see
:class:`Snapshots`): the points of a learning curve. ``resume=True``
continues from the checkpoint; the result is identical to an uninterrupted run.
The folder's safety rules (one writer, results never overwritten, checkpoint
on SIGINT / SIGTERM) are in :mod:`evolution.runfolder`.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evolution import artifacts, bounds, curriculum, restarts, runfolder
from evolution.loop import ProgressBar, Reporter, run_generations
from evolution.runfolder import CHECKPOINT_FILE, CONFIG_FILE, StopSignals
from evolution.teams import TEAM_FILE, EvolvedTeam
from evolution.trainer import METRIC_COLUMNS, Evolution, EvolveConfig, restart_seeds
from pursuit_common.atomic import atomic_savez, atomic_write_text
from pursuit_env.evaluate import HELD_OUT_EPISODES, HELD_OUT_SEED, run_episodes, summarize

METRICS_FILE = "metrics.csv"
SNAPSHOT_DIR, CLOCK_FILE = "snapshots", "clock.json"
#: Held-out episodes per genome that pick a snapshot's best team (the end of the run
#: picks on ``final_episodes``; a snapshot is a curve's point, kept cheap).
SNAPSHOT_EPISODES = 20


@dataclass
class EvolveResult:
    """What :func:`evolve` returns.

    Attributes:
        metrics: (G, 6) per-generation metrics (``trainer.METRIC_COLUMNS``), the
            mean over the restarts.
        team: the best team as a policy.
        summary: held-out evaluation of the best team (mean and 95% CI).
        out: the output folder, if any.
        cost: (G, 2) each generation's episodes and env steps (``metrics.csv``'s
            last two columns).
    """

    metrics: np.ndarray
    team: EvolvedTeam
    summary: dict
    out: Path | None
    cost: np.ndarray | None = None


class RunFolder(Reporter):
    """What a run reads and writes in its folder ``out`` (claimed by the caller,
    :func:`evolution.runfolder.claimed`), each file atomically: a resumed run's checkpoint
    (:meth:`restore`); ``config.json`` once the run is known to be valid (a refused
    resume changes nothing); ``checkpoint.npz`` and ``metrics.csv`` at every checkpoint;
    the finished run's results (:meth:`finish`)."""

    def __init__(self, out: Path, resume: bool = False) -> None:
        self.out, self.resume = out, resume

    def restore(self, evo: Evolution) -> None:
        """Continue ``evo`` from the folder's checkpoint, if resumed and there is one; a
        corrupt or foreign checkpoint, or a finished run, is refused (one line)."""
        path = self.out / CHECKPOINT_FILE
        if not (self.resume and path.exists()):
            return
        evo.load_checkpoint(path)
        if evo.generation >= evo.config.generations and (self.out / "summary.json").exists():
            raise ValueError(f"--resume {self.out}: the run is finished at generation "
                             f"{evo.generation}; {runfolder.extend_hint(self.out, evo.generation)}")

    def start(self, evo: Evolution) -> None:  # noqa: D102
        atomic_write_text(self.out / CONFIG_FILE, json.dumps(evo.config.to_dict(), indent=2) + "\n")

    def checkpoint(self, evo: Evolution) -> None:  # noqa: D102
        evo.save_checkpoint(self.out / CHECKPOINT_FILE)
        atomic_write_text(self.out / METRICS_FILE, metrics_csv(mean_metrics(evo)[: evo.generation],
                                                                    evo.cost[: evo.generation]))

    def finish(self, result: EvolveResult, evo: Evolution, picked: int, fitness: np.ndarray,
               gif: bool, stop: StopSignals) -> None:
        """A finished run's files: the picked restart's population, the best team, the
        reward curve and its episode's GIF, and ``summary.json`` last (its presence marks
        a finished run; a signal before it leaves the run resumable)."""
        c, out = evo.config, self.out
        atomic_savez(out / "population.npz", population=evo.state.population[picked],
                     fitness=fitness[picked])
        result.team.save(out / TEAM_FILE, method=c.method, evaluation=c.evaluation,
                         generations=evo.generation)
        artifacts.plot_reward(result.metrics, out / "reward.png",
                              marks=curriculum.stage_marks(evo.stages, evo.generation),
                              title=f"{c.method}, cp={c.operators.crossover_rate}, "
                                    f"mp={c.operators.mutation_rate}/{c.operators.mutation_unit}")
        if gif:
            artifacts.animate_team(result.team, out / "best_episode.gif")
        if stop.requested:
            raise stop.interrupted(evo.generation)
        atomic_write_text(out / "summary.json", json.dumps(result.summary, indent=2) + "\n")


class Snapshots(Reporter):
    """The best team every ``every`` generations and at the last: ``snapshots/gen_GGGGGG.npz``.

    Each snapshot is the team the run would return if it ended there, picked
    the way the end of the run picks (:meth:`Evolution.final_fitness`, then
    :func:`evolution.restarts.pick`) but on :data:`SNAPSHOT_EPISODES` held-out
    episodes per genome; the pick changes no GA state, so a run gives the same
    result with or without snapshots. A snapshot is a ``team.npz`` (``pursuit
    eval`` plays it) whose metadata adds ``generation``, the training cost so
    far (``env_steps``, ``agent_steps``: every restart's play, what the team
    cost) and the process's ``wall_seconds`` and
    ``cpu_seconds`` since the run began, snapshot picks included. The clock
    survives a resume: ``snapshots/clock.json``, written at every checkpoint,
    holds the time spent up to the checkpoint the run resumes from.
    """

    def __init__(self, out: Path, every: int) -> None:
        self.dir, self.every = out / SNAPSHOT_DIR, every
        self.clock = (time.time(), time.process_time())
        self.spent = (0.0, 0.0)

    def start(self, evo: Evolution) -> None:  # noqa: D102
        self.dir.mkdir(exist_ok=True)
        self.clock = (time.time(), time.process_time())
        self.spent = (0.0, 0.0)
        if evo.generation:
            try:
                saved = json.loads((self.dir / CLOCK_FILE).read_text())
                self.spent = (float(saved["wall_seconds"]), float(saved["cpu_seconds"]))
            except (OSError, ValueError, KeyError, TypeError):
                pass  # snapshots asked for only now: the clock starts at the resume

    def seconds(self) -> tuple[float, float]:
        """(wall, CPU) seconds since the run began (over every resume)."""
        return (self.spent[0] + time.time() - self.clock[0],
                self.spent[1] + time.process_time() - self.clock[1])

    def generation(self, evo: Evolution, row: np.ndarray) -> None:  # noqa: D102
        g = evo.generation
        if g % self.every and g != evo.config.generations:
            return
        teams, scores = evo.best_teams(evo.final_fitness(SNAPSHOT_EPISODES))
        config = evo.config
        team = EvolvedTeam(teams[restarts.pick(scores)], config.network, evo.env, seed=config.seed)
        # every restart's play: the cost of this team (``Evolution.cost`` counts one run)
        env_steps = int(evo.cost[:g, 1].sum()) * len(evo.run_seeds)
        wall, cpu = self.seconds()
        team.save(self.dir / f"gen_{g:06d}.npz", method=config.method,
                  evaluation=config.evaluation, generation=g, restarts=len(evo.run_seeds),
                  env_steps=env_steps, agent_steps=env_steps * evo.env.n_predators,
                  wall_seconds=round(wall, 3), cpu_seconds=round(cpu, 3),
                  pick_episodes=SNAPSHOT_EPISODES)

    def checkpoint(self, evo: Evolution) -> None:  # noqa: D102
        wall, cpu = self.seconds()
        atomic_write_text(self.dir / CLOCK_FILE, json.dumps(
            {"generation": evo.generation, "wall_seconds": round(wall, 3),
             "cpu_seconds": round(cpu, 3)}) + "\n")


def read_snapshots(out: str | Path) -> list[dict]:
    """The metadata of a run folder's snapshots (:class:`Snapshots`), by generation, each
    with its ``path``; ``[]`` if it has none."""
    rows = []
    for path in sorted((Path(out) / SNAPSHOT_DIR).glob("gen_*.npz")):
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
        rows.append({**meta, "path": path})
    return sorted(rows, key=lambda r: r["generation"])


def mean_metrics(evo: Evolution) -> np.ndarray:
    """(G, 6) metrics: the mean over the runs of ``evo`` (one run: its own, exactly)."""
    if evo.metrics.shape[0] == 1:
        return evo.metrics[0]
    return evo.metrics.mean(axis=0, dtype=np.float64).astype(np.float32)


def metrics_csv(metrics: np.ndarray, cost: np.ndarray | None = None) -> str:
    """``metrics.csv`` text: ``generation``, :data:`METRIC_COLUMNS`, then (with
    ``cost``, (G, 2)) the generation's ``episodes`` and ``env_steps``."""
    lines = [",".join(("generation", *METRIC_COLUMNS, *(("episodes", "env_steps")
                                                        if cost is not None else ())))]
    for g, row in enumerate(metrics, start=1):
        extra = f",{cost[g - 1, 0]},{cost[g - 1, 1]}" if cost is not None else ""
        lines.append(f"{g}," + ",".join(f"{v:.6g}" for v in row) + extra)
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class RunOptions:
    """How :func:`evolve` runs beside its configuration (the arguments of that name),
    checked when built."""

    progress: bool = True
    eval_episodes: int = HELD_OUT_EPISODES
    gif: bool = True
    snapshot_every: int = 0
    stop_after: int | None = None
    warn: Callable[[str], None] | None = None

    def __post_init__(self) -> None:
        # The config checked its own bounds when it was built (``EvolveConfig.__post_init__``).
        bounds.check_int("eval_episodes", self.eval_episodes, 1, bounds.MAX_EPISODES)
        every = self.snapshot_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 0:
            raise ValueError(f"snapshot_every must be an integer >= 0, got {every!r}")


def evolve(
    config: EvolveConfig,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    eval_episodes: int = HELD_OUT_EPISODES,
    gif: bool = True,
    stop_after: int | None = None,
    warn: Callable[[str], None] | None = None,
    snapshot_every: int = 0,
) -> EvolveResult:
    """Run one evolution (see module docstring).

    Args:
        config: the run, complete; with ``resume`` the saved run's own (only the
            options that may change on a resume, ``generations`` and
            ``checkpoint_every``, may differ: the checkpoint refuses another run).
        out: output folder (``None``: nothing written).
        resume: continue the run in ``out`` from its checkpoint.
        progress: show a tqdm bar with the live team reward.
        eval_episodes: held-out episodes for the best team's summary, from seed
            :data:`~pursuit_env.evaluate.HELD_OUT_SEED` (``pursuit eval``'s
            protocol, so ``pursuit eval OUT`` reports the same score by default).
        gif: write ``best_episode.gif``.
        stop_after: stop (after a checkpoint) once this generation is reached;
            for tests of interruption.
        warn: called with a one-line warning once the run is known to be valid
            (``generations`` that leave the run's own game no generation); default
            :func:`warnings.warn`.
        snapshot_every: keep the best team every so many generations and at
            the last in ``out/snapshots`` (:class:`Snapshots`; 0: none).

    SIGINT and SIGTERM stop the run after the current generation with a
    checkpoint and raise :class:`~evolution.runfolder.RunInterrupted`.
    """
    opts = RunOptions(progress, eval_episodes, gif, snapshot_every, stop_after, warn)
    out = Path(out) if out is not None else None
    folder = RunFolder(out, resume) if out is not None else None
    # The folder is claimed (created, locked, checked) before anything in it is read,
    # written or deleted.
    with StopSignals(out) as stop, runfolder.claimed(out, resume):
        return _evolve(config, folder, opts, stop)


def _evolve(config: EvolveConfig, folder: RunFolder | None, opts: RunOptions,
            stop: StopSignals) -> EvolveResult:
    seeds = restart_seeds(config.seed, config.restarts)
    evo = Evolution(config, seeds)
    if folder is not None:
        folder.restore(evo)
    message = curriculum.own_game_warning(config.stages, config.generations)
    if message:
        (opts.warn or (lambda m: warnings.warn(m, UserWarning, stacklevel=3)))(message)
    reporters: list[Reporter] = [ProgressBar()] if opts.progress else []
    if folder is not None:
        reporters.append(folder)
        if opts.snapshot_every:
            reporters.append(Snapshots(folder.out, opts.snapshot_every))
    out = folder.out if folder is not None else None
    started = (time.time(), time.process_time())
    run_generations(evo, config.generations, reporters, config.checkpoint_every, opts.stop_after,
                    should_stop=lambda: stop.requested)
    if stop.requested:
        raise stop.interrupted(evo.generation)
    if evo.generation < config.generations:  # stopped early by stop_after
        return EvolveResult(mean_metrics(evo)[: evo.generation].copy(), None, {}, out,
                            evo.cost[: evo.generation].copy())
    fitness = evo.final_fitness()
    teams, scores = evo.best_teams(fitness)
    picked = restarts.pick(scores)
    team = EvolvedTeam(teams[picked], config.network, evo.env, seed=config.seed)
    # pursuit eval's protocol: the same episodes and the team's ties seeded alike.
    held_out = run_episodes(team.reseeded(HELD_OUT_SEED), evo.env, opts.eval_episodes,
                            seed=HELD_OUT_SEED)
    summary = _summary(evo, held_out, started, restarts.summary(evo.run_seeds, scores, picked))
    result = EvolveResult(mean_metrics(evo).copy(), team, summary, out, evo.cost.copy())
    if folder is not None:
        folder.finish(result, evo, picked, fitness, opts.gif, stop)
    return result


def _summary(evo: Evolution, held_out: Any, started: tuple[float, float],
             picks: dict) -> dict:
    """``summary.json``: the held-out score and the cost, summed over the run and given per
    curriculum stage (the last entry is the run's own game)."""
    cost = evo.cost[: evo.generation]
    env_steps, n_runs, robots = int(cost[:, 1].sum()), len(evo.run_seeds), evo.env.n_predators
    stages, start = [], 0
    for st in evo.stages:
        n = st.generations if st.index < len(evo.stages) - 1 else evo.generation - start
        n = max(0, min(n, evo.generation - start))
        part = cost[start : start + n]
        stages.append({"stage": st.index, "generations": n, "game": st.game,
                       "capture_bonus": st.capture_bonus,
                       "episodes_per_generation": st.episodes_per_generation,
                       "episodes": int(part[:, 0].sum()), "env_steps": int(part[:, 1].sum()),
                       "episodes_per_generation_all_genomes": int(part[0, 0]) if n else 0})
        start += n
    summary = {"held_out": {**summarize(held_out), "seed": HELD_OUT_SEED},
               "generations": evo.generation,
               "episodes": int(cost[:, 0].sum()), "stages": stages,
               "env_steps": env_steps, "agent_steps": env_steps * robots,
               # ``env_steps`` is one restart's play; the team cost all of them
               "env_steps_all_restarts": env_steps * n_runs,
               "agent_steps_all_restarts": env_steps * n_runs * robots,
               "wall_seconds": time.time() - started[0],
               "cpu_seconds": time.process_time() - started[1],
               "restarts": picks}
    method = evo.selection.summary(evo.state)  # per restart: e.g. an archive's coverage
    if method:
        summary["method"] = method
    return summary
