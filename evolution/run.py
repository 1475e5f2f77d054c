"""``evolve``: one evolution run with its output folder (the API behind ``pursuit evolve``).

The folder holds ``config.json`` (enough to rerun), ``metrics.csv`` (one row a
generation), ``checkpoint.npz`` (written atomically every ``checkpoint_every``
generations), and at the end ``population.npz``, ``team.npz`` (the best team),
``summary.json``, ``reward.png`` and ``best_episode.gif``. ``resume=True``
continues from the checkpoint; the result is identical to an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evolution import artifacts
from evolution.loop import ProgressBar, Reporter, run_generations
from evolution.teams import TEAM_FILE, EvolvedTeam
from evolution.trainer import METRIC_COLUMNS, Evolution, EvolveConfig
from pursuit_env.atomic import atomic_savez, atomic_write_text
from pursuit_env.evaluate import run_episodes, summarize

CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE = "config.json", "metrics.csv", "checkpoint.npz"


@dataclass
class EvolveResult:
    """What :func:`evolve` returns.

    Attributes:
        metrics: (G, 6) per-generation metrics (``trainer.METRIC_COLUMNS``).
        team: the best team as a policy.
        summary: held-out evaluation of the best team (mean and 95% CI).
        out: the output folder, if any.
    """

    metrics: np.ndarray
    team: EvolvedTeam
    summary: dict
    out: Path | None


class RunFolder(Reporter):
    """Checkpoints of a run folder: ``checkpoint.npz`` and ``metrics.csv``, atomically."""

    def __init__(self, out: Path) -> None:
        self.out = out

    def checkpoint(self, evo: Evolution) -> None:  # noqa: D102
        evo.save_checkpoint(self.out / CHECKPOINT_FILE)
        atomic_write_text(self.out / METRICS_FILE, metrics_csv(evo.metrics[0, : evo.generation]))


def metrics_csv(metrics: np.ndarray) -> str:
    """``metrics.csv`` text: ``generation`` then :data:`METRIC_COLUMNS`."""
    lines = [",".join(("generation", *METRIC_COLUMNS))]
    for g, row in enumerate(metrics, start=1):
        lines.append(f"{g}," + ",".join(f"{v:.6g}" for v in row))
    return "\n".join(lines) + "\n"


def prepare_output(out: Path, resume: bool) -> None:
    """Check that ``out`` may be used; never overwrite an earlier run unasked."""
    if resume:
        if not (out / CONFIG_FILE).exists():
            raise ValueError(f"--resume {out}: no {CONFIG_FILE} there, nothing to resume")
        return
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} already holds files; choose another folder or --resume it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PermissionError(f"--out {out} cannot be created: {exc.strerror}") from None
    if not os.access(out, os.W_OK):
        raise PermissionError(f"--out {out} is not writable")


def load_config(out: Path) -> EvolveConfig:
    """The configuration saved in a run folder."""
    try:
        return EvolveConfig.from_dict(json.loads((out / CONFIG_FILE).read_text()))
    except (OSError, json.JSONDecodeError, TypeError) as exc:
        raise ValueError(f"{out / CONFIG_FILE} is unreadable: {exc}") from None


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
    """
    out = Path(out) if out is not None else None
    if out is not None:
        prepare_output(out, resume)
        if resume:
            saved = load_config(out)
            config = EvolveConfig.from_dict({**saved.to_dict(), "generations": config.generations})
    evo = Evolution(config)
    if resume and out is not None and (out / CHECKPOINT_FILE).exists():
        evo.load_checkpoint(out / CHECKPOINT_FILE)  # rejects a corrupt or foreign checkpoint
    if out is not None:
        # Written only once the run is known to be valid: a refused resume changes nothing.
        atomic_write_text(out / CONFIG_FILE, json.dumps(config.to_dict(), indent=2) + "\n")

    reporters: list[Reporter] = []
    if progress:
        reporters.append(ProgressBar(config.generations, f"evolve {config.method}"))
    if out is not None:
        reporters.append(RunFolder(out))
    t0 = time.time()
    run_generations(evo, config.generations, reporters, config.checkpoint_every, stop_after)
    if evo.generation < config.generations:  # stopped early by stop_after
        return EvolveResult(evo.metrics[0, : evo.generation], None, {}, out)
    fitness = evo.final_fitness()
    team = EvolvedTeam(evo.best_team(0, fitness), config.network, evo.env, seed=config.seed)
    held_out = run_episodes(team, evo.env, eval_episodes, seed=config.seed + 1_000_003)
    env_steps = evo.generation * config.episodes_per_generation_played() * evo.env.max_cycles
    summary = {"held_out": summarize(held_out), "generations": evo.generation,
               "env_steps": env_steps, "agent_steps": env_steps * evo.env.n_predators,
               "wall_seconds": time.time() - t0}
    if out is not None:
        atomic_savez(out / "population.npz", population=evo.state.population[0],
                     fitness=fitness[0])
        team.save(out / TEAM_FILE, method=config.method, evaluation=config.evaluation,
                  generations=evo.generation)
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        artifacts.plot_reward(evo.metrics[0], out / "reward.png",
                              title=f"{config.method}, cp={config.operators.crossover_rate}, "
                                    f"mp={config.operators.mutation_rate}/"
                                    f"{config.operators.mutation_unit}")
        if gif:
            artifacts.animate_episode(team, evo.env, out / "best_episode.gif",
                                      seed=config.seed + 1_000_003)
    return EvolveResult(evo.metrics[0].copy(), team, summary, out)
