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

    def checkpoint() -> None:
        if out is not None:
            evo.save_checkpoint(out / CHECKPOINT_FILE)
            atomic_write_text(out / METRICS_FILE, metrics_csv(evo.metrics[0, : evo.generation],
                                                               evo.cost[: evo.generation]))

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.generations, initial=evo.generation, unit="gen",
                   desc=f"evolve {config.method}", dynamic_ncols=True)
    t0 = time.time()
    recent: list[float] = []
    while evo.generation < config.generations:
        row = evo.step()
        recent = (recent + [float(row[0, 0])])[-200:]
        if bar is not None:
            bar.update(1)
            if evo.generation % 20 == 0:
                window = evo.metrics[0, max(0, evo.generation - 200) : evo.generation, 5]
                bar.set_postfix(team_reward=f"{np.mean(recent):.1f}", capture=f"{window.mean():.0%}")
        every = config.checkpoint_every
        if every and evo.generation % every == 0:
            checkpoint()
        if stop_after is not None and evo.generation >= stop_after:
            checkpoint()
            if bar is not None:
                bar.close()
            return EvolveResult(evo.metrics[0, : evo.generation], None, {}, out)
    if bar is not None:
        bar.close()
    checkpoint()
    fitness = evo.final_fitness()
    team = EvolvedTeam(evo.best_team(0, fitness), config.network, evo.env, seed=config.seed)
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
        stages.append({"stage": st.index, "generations": n, "env": st.env,
                       "capture_bonus": st.capture_bonus,
                       "episodes_per_generation": st.episodes_per_generation,
                       "episodes": int(part[:, 0].sum()), "env_steps": int(part[:, 1].sum()),
                       "episodes_per_generation_all_genomes": int(part[0, 0]) if n else 0})
        start += n
    summary = {"held_out": summarize(held_out), "generations": evo.generation,
               "episodes": int(cost[:, 0].sum()), "stages": stages,
               "env_steps": env_steps, "agent_steps": env_steps * evo.env.n_predators,
               "wall_seconds_this_session": time.time() - t0}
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
