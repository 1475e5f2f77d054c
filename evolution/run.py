"""``evolve``: one evolution run with its output folder (the API behind ``pursuit evolve``).

The folder holds ``config.json`` (enough to rerun), ``metrics.csv`` (one row a
generation), ``checkpoint.npz`` (written atomically every ``checkpoint_every``
generations), and at the end ``population.npz``, ``team.npz`` (the best team),
``summary.json``, ``reward.png`` and ``best_episode.gif``. With
``config.restarts`` R > 1 the folder holds R runs evolved in lockstep
(:mod:`evolution.restarts`): ``metrics.csv`` logs the mean over the restarts
of each column, and the team, ``population.npz`` and the GIF are those of the
restart picked by held-out fitness. ``resume=True``
continues from the checkpoint; the result is identical to an uninterrupted run.
The folder's safety rules (one writer, results never overwritten, checkpoint
on SIGINT / SIGTERM) are in :mod:`evolution.runfolder`.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evolution import artifacts, bounds, restarts, runfolder
from evolution.loop import ProgressBar, Reporter, run_generations
from evolution.teams import TEAM_FILE, EvolvedTeam
from evolution.trainer import METRIC_COLUMNS, Evolution, EvolveConfig
from pursuit_common.atomic import atomic_savez, atomic_write_text
from pursuit_env.evaluate import run_episodes, summarize

CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE = "config.json", "metrics.csv", "checkpoint.npz"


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
    """Checkpoints of a run folder: ``checkpoint.npz`` and ``metrics.csv``, atomically."""

    def __init__(self, out: Path) -> None:
        self.out = out

    def checkpoint(self, evo: Evolution) -> None:  # noqa: D102
        evo.save_checkpoint(self.out / CHECKPOINT_FILE)
        atomic_write_text(self.out / METRICS_FILE, metrics_csv(mean_metrics(evo)[: evo.generation],
                                                                    evo.cost[: evo.generation]))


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


def prepare_output(out: Path, resume: bool) -> None:
    """Check that ``out`` may be used (the caller holds its lock); never overwrite a run unasked."""
    if resume:
        runfolder.check_resume(out)
    else:
        runfolder.check_fresh(out)


def load_config(out: Path) -> EvolveConfig:
    """The configuration saved in a run folder (from the checkpoint if ``config.json`` is lost)."""
    try:
        return EvolveConfig.from_dict(json.loads((out / CONFIG_FILE).read_text()))
    except (OSError, ValueError, TypeError, AttributeError) as exc:
        saved = runfolder.config_from_checkpoint(out)
        if saved is not None:
            return EvolveConfig.from_dict(saved)
        raise ValueError(f"{out / CONFIG_FILE} is unreadable: {exc}; start a new --out (the "
                         f"folder's other files are left as they are)") from None


def evolve(
    config: EvolveConfig,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    eval_episodes: int = 200,
    gif: bool = True,
    stop_after: int | None = None,
) -> EvolveResult:
    """Run one evolution (see module docstring).

    Args:
        config: the run; with ``resume`` the folder's saved config is used and
            only ``generations`` may differ (to extend a run).
        out: output folder (``None``: nothing written).
        resume: continue the run in ``out`` from its checkpoint.
        progress: show a tqdm bar with the live team reward.
        eval_episodes: held-out episodes for the best team's summary.
        gif: write ``best_episode.gif``.
        stop_after: stop (after a checkpoint) once this generation is reached;
            for tests of interruption.

    SIGINT and SIGTERM stop the run after the current generation with a
    checkpoint and raise :class:`~evolution.runfolder.RunInterrupted`.
    """
    bounds.check_evolve(config, eval_episodes)
    out = Path(out) if out is not None else None
    if out is not None and resume and not out.is_dir():
        raise ValueError(f"--resume {out}: no such folder")
    created = out is not None and not out.exists()
    with runfolder.StopSignals() as stop:
        if out is None:
            return _evolve(config, None, False, progress, eval_episodes, gif, stop_after, stop)
        try:
            with runfolder.locked(out):
                return _evolve(config, out, resume, progress, eval_episodes, gif, stop_after, stop)
        except Exception:
            if created and out.is_dir() and [p.name for p in out.iterdir()] == [runfolder.LOCK_FILE]:
                (out / runfolder.LOCK_FILE).unlink()  # a refused run leaves nothing behind
                out.rmdir()
            raise


def _evolve(config: EvolveConfig, out: Path | None, resume: bool, progress: bool,
            eval_episodes: int, gif: bool, stop_after: int | None,
            stop: runfolder.StopSignals) -> EvolveResult:
    if out is not None:
        prepare_output(out, resume)
        if resume:
            saved = load_config(out)
            config = EvolveConfig.from_dict({**saved.to_dict(), "generations": config.generations})
    seeds = restarts.restart_seeds(config.seed, config.restarts)
    evo = Evolution(config, seeds)
    if resume and out is not None and (out / CHECKPOINT_FILE).exists():
        evo.load_checkpoint(out / CHECKPOINT_FILE)  # rejects a corrupt or foreign checkpoint
        if evo.generation >= config.generations and (out / "summary.json").exists():
            raise ValueError(f"--resume {out}: the run is finished at generation "
                             f"{evo.generation}; give --generations above it to extend the run")
    if out is not None:
        # Written only once the run is known to be valid: a refused resume changes nothing.
        atomic_write_text(out / CONFIG_FILE, json.dumps(config.to_dict(), indent=2) + "\n")

    reporters: list[Reporter] = []
    if progress:
        reporters.append(ProgressBar(config.generations, f"evolve {config.method}"))
    if out is not None:
        reporters.append(RunFolder(out))
    t0 = time.time()
    run_generations(evo, config.generations, reporters, config.checkpoint_every, stop_after,
                    should_stop=lambda: stop.requested)
    if stop.requested:
        raise stop.interrupted(out, evo.generation)
    if evo.generation < config.generations:  # stopped early by stop_after
        return EvolveResult(mean_metrics(evo)[: evo.generation].copy(), None, {}, out,
                            evo.cost[: evo.generation].copy())
    fitness = evo.final_fitness()
    teams, scores = evo.best_teams(fitness)
    picked = restarts.pick(scores)
    team = EvolvedTeam(teams[picked], config.network, evo.env, seed=config.seed)
    held_out = run_episodes(team, evo.env, eval_episodes, seed=config.seed + 1_000_003)
    # The cost: episodes (and env steps) played per generation, summed over the
    # run and given per curriculum stage (the last entry is the run's own game).
    cost = evo.cost[: evo.generation]
    env_steps = int(cost[:, 1].sum())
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
    summary = {"held_out": summarize(held_out), "generations": evo.generation,
               "episodes": int(cost[:, 0].sum()), "stages": stages,
               "env_steps": env_steps, "agent_steps": env_steps * evo.env.n_predators,
               "wall_seconds": time.time() - t0,
               "restarts": restarts.summary(seeds, scores, picked)}
    method = evo.selection.summary(evo.state)  # per restart: e.g. an archive's coverage
    if method:
        summary["method"] = method
    if out is not None:
        # summary.json is written last: its presence marks a finished run.
        atomic_savez(out / "population.npz", population=evo.state.population[picked],
                     fitness=fitness[picked])
        team.save(out / TEAM_FILE, method=config.method, evaluation=config.evaluation,
                  generations=evo.generation)
        artifacts.plot_reward(mean_metrics(evo), out / "reward.png",
                              title=f"{config.method}, cp={config.operators.crossover_rate}, "
                                    f"mp={config.operators.mutation_rate}/"
                                    f"{config.operators.mutation_unit}")
        if gif:
            artifacts.animate_episode(team, evo.env, out / "best_episode.gif",
                                      seed=config.seed + 1_000_003)
        if stop.requested:
            raise stop.interrupted(out, evo.generation)
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return EvolveResult(mean_metrics(evo).copy(), team, summary, out, evo.cost.copy())
