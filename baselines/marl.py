"""Cooperative multi-agent RL for the pursuit game through BenchMARL (MAPPO, IPPO, QMIX, VDN, IQL, ...).

The algorithms are BenchMARL's (on TorchRL), one file each in
:mod:`baselines.marl_algorithms`; this module is the training program around them,
read top to bottom:

1. :class:`MarlConfig` -- every argument in one dataclass (the CLI's flags), checked
   by :func:`check_marl_config` (fields, memory bound).
2. :func:`make_experiment` -- a BenchMARL ``Experiment`` on the pursuit task
   (:mod:`baselines.marl_task`) over the native batched env
   (:mod:`baselines.torchrl_env`): B worlds stepped per call, one policy shared
   by the 20 predators; centralised parts (MAPPO's critic, QMIX's mixer) read the
   global state.
3. :func:`train` -- ``Experiment.run()`` with the trainer's callback
   (:mod:`baselines.marl_run`): per iteration, collect one episode of every world
   (``n_worlds x max_cycles`` env steps), train on it, switch the curriculum stage
   at its boundary, evaluate the shared policy on held-out episodes every
   ``eval_every`` iterations, checkpoint atomically every ``checkpoint_seconds``
   and on SIGINT / SIGTERM (:mod:`baselines.marl_checkpoint`). ``resume=True``
   continues from the checkpoint with the same result as an uninterrupted run.
4. The model: ``model.npz`` (weights only) and ``model.json`` (the sidecar), played
   without torch by :class:`baselines.marl_policy.MarlTeam`; plus ``metrics.csv``,
   ``summary.json`` and ``reward.png``. The final held-out score is
   ``pursuit eval``'s protocol (:data:`~pursuit_env.evaluate.HELD_OUT_EPISODES`
   episodes, seed :data:`~pursuit_env.evaluate.HELD_OUT_SEED`, the team's own seed
   the same), so the final line, ``summary.json`` and ``pursuit eval`` agree.

The curriculum is the one the GA's study found: the random-tie prey and a bonus per
encircled step first, then the paper's game (``curriculum="encircle"``, see
:mod:`baselines.curriculum`). Needs the ``marl`` extra.
"""

from __future__ import annotations

import contextlib
import json
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pursuit_env  # noqa: F401 - sets OpenMP's passive wait before torch loads its runtime
from baselines import marl_algorithms
from baselines.curriculum import Stage, stage_steps
from baselines.marl_checkpoint import (
    CHECKPOINT,
    load_checkpoint,
    restore_world,
    save_checkpoint,
    world_tensors,
)
from baselines.marl_config import (
    MEMORY_BUDGET,
    RESUMABLE,
    MarlConfig,
    check_marl_config,
    check_memory,
)
from baselines.marl_policy import MarlTeam, save_policy
from pursuit_common.atomic import atomic_write_csv, atomic_write_text
from pursuit_common.signals import StopSignals
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import HELD_OUT_SEED, run_episodes, summarize

#: Held-out evaluation of the trainers: ``pursuit eval``'s seed (the toolkit's one protocol)
#: for the episodes and the team's own draws; training worlds come from the run's own seed.
EVAL_SEED = HELD_OUT_SEED
#: Default budgets (agent-steps), from the registry.
DEFAULT_AGENT_STEPS = {n: a.agent_steps for n, a in marl_algorithms.REGISTRY.items()}


# -- the experiment ------------------------------------------------------------
def make_experiment(cfg: MarlConfig, stage: Stage, folder: str, callbacks: list[Any] | None = None
                    ) -> Any:
    """A BenchMARL experiment of ``cfg`` whose env plays ``stage`` (scratch files in ``folder``)."""
    import logging
    import warnings

    import torch.nn as nn
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from baselines.marl_task import PursuitTask

    game = stage.config(cfg.game_config())
    task = PursuitTask.PURSUIT.get_task({
        "game": game.to_dict(), "reward": stage.reward or cfg.reward,
        "capture_bonus": float(stage.capture_bonus or 0.0)})
    ec = ExperimentConfig.get_from_yaml()
    frames = cfg.n_worlds * game.max_cycles  # one episode of every world per iteration
    ec.on_policy_collected_frames_per_batch = ec.off_policy_collected_frames_per_batch = frames
    ec.on_policy_n_envs_per_worker = ec.off_policy_n_envs_per_worker = cfg.n_worlds
    ec.max_n_frames = frames * n_iterations(cfg)
    ec.on_policy_n_minibatch_iters = cfg.epochs
    ec.on_policy_minibatch_size = min(cfg.minibatch_frames, frames)
    ec.off_policy_memory_size = cfg.buffer_frames
    ec.off_policy_train_batch_size = cfg.batch_frames
    ec.off_policy_n_optimizer_steps = cfg.updates_per_iteration
    ec.exploration_eps_init, ec.exploration_eps_end = cfg.eps_start, cfg.eps_end
    ec.exploration_anneal_frames = max(1, ec.max_n_frames // 3)
    ec.lr, ec.gamma = cfg.lr, cfg.gamma
    # No BenchMARL loggers (csv, wandb: the run writes its own metrics.csv), no evaluation
    # of its own, no checkpoints of its own (the callback writes checkpoint.pt).
    ec.evaluation, ec.render, ec.loggers, ec.create_json = False, False, [], False
    ec.checkpoint_interval, ec.checkpoint_at_end = 0, False
    ec.exclude_buffer_from_checkpoint = False  # its sampler state keeps a resume identical
    ec.save_folder = folder
    ac = cfg.algorithm.algorithm_config(cfg)
    model = MlpConfig(num_cells=list(cfg.hidden), activation_class=nn.Tanh, layer_class=nn.Linear)
    critic = MlpConfig(num_cells=list(cfg.critic_hidden), activation_class=nn.Tanh,
                       layer_class=nn.Linear)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines on buffer creation
    with warnings.catch_warnings():
        # TorchRL 0.11 renames SyncDataCollector, which BenchMARL 1.5 still builds.
        warnings.filterwarnings("ignore", message="SyncDataCollector has been deprecated")
        return Experiment(task=task, algorithm_config=ac, model_config=model,
                          critic_model_config=critic, seed=cfg.seed, config=ec, callbacks=callbacks)


def n_iterations(cfg: MarlConfig) -> int:
    """Iterations of the run: its budget in whole episodes of every world."""
    per = cfg.n_worlds * cfg.game_config().max_cycles * cfg.game_config().n_predators
    return max(1, math.ceil(cfg.budget() / per))


def policy_weights(exp: Any) -> list[Any]:
    """The shared policy's layers as numpy arrays ``[w0, b0, w1, b1, ...]`` (``(out, in)``)."""
    sd = exp.group_policies["agents"].state_dict()
    layers = sorted({int(k.split(".")[-2]) for k in sd if k.endswith(".weight") and ".mlp.params." in k})
    out = []
    for i in layers:
        w = next(v for k, v in sd.items() if k.endswith(f".mlp.params.{i}.weight"))
        b = next(v for k, v in sd.items() if k.endswith(f".mlp.params.{i}.bias"))
        out += [w.detach().cpu().numpy().copy(), b.detach().cpu().numpy().copy()]
    return out


def current_team(exp: Any, cfg: MarlConfig, seed: int = EVAL_SEED) -> MarlTeam:
    """The policy being trained, as a numpy team (what the saved model will play); its own
    draws seeded as ``pursuit eval`` seeds them."""
    return MarlTeam(policy_weights(exp), "tanh", cfg.action_rule, seed)


def evaluate_team(team: MarlTeam, game: PursuitConfig, episodes: int, seed: int = EVAL_SEED
                  ) -> dict[str, float]:
    """Held-out team reward and capture rate of ``team`` on ``game``."""
    s = summarize(run_episodes(team, game, episodes=episodes, seed=seed, batch=500))
    return {"team_reward": s["team_reward"]["mean"], "capture_rate": s["captured"]["mean"]}


def _env(exp: Any) -> Any:
    from baselines.torchrl_env import game_of

    return game_of(exp.collector.env)


def set_stage(exp: Any, cfg: MarlConfig, stage: Stage) -> None:
    """Make the training env play ``stage`` from its next step on."""
    env = _env(exp)
    env.set_game(stage.config(cfg.game_config()))
    env.reward_mode = stage.reward or cfg.reward
    env.capture_bonus = float(stage.capture_bonus or 0.0)


# -- the run -------------------------------------------------------------------
class RunPlan:
    """A run's schedule and running state, shared by :func:`train` and its callback."""

    def __init__(self, cfg: MarlConfig, out: Path) -> None:
        self.cfg, self.out = cfg, out
        self.stages = cfg.stages()
        self.total = n_iterations(cfg)
        per_stage = stage_steps(self.total, self.stages)
        self.bounds = [sum(per_stage[:k]) for k in range(len(self.stages))]
        game = cfg.game_config()
        self.env_per_it = cfg.n_worlds * game.max_cycles
        self.agent_per_it = self.env_per_it * game.n_predators
        self.rows: list[dict[str, Any]] = []
        self.cost = {"wall_seconds": 0.0, "cpu_seconds": 0.0}
        self.t0, self.c0, self.last_ck = time.time(), time.process_time(), time.time()
        self.stop: Any = None
        self.bar: Any = None

    def stage_of(self, it: int) -> int:
        """The curriculum stage of iteration ``it`` (0-based)."""
        return max(k for k in range(len(self.stages)) if self.bounds[k] <= it)

    def describe(self, k: int) -> str:
        """The progress bar's label in stage ``k``."""
        return f"{self.cfg.algo} stage {k + 1}/{len(self.stages)}"

    def now_cost(self) -> dict[str, float]:
        """The cost so far, earlier sessions of the run included."""
        return {"wall_seconds": self.cost["wall_seconds"] + time.time() - self.t0,
                "cpu_seconds": self.cost["cpu_seconds"] + time.process_time() - self.c0}

    def row(self, it: int, ret: float, losses: dict[str, float]) -> dict[str, Any]:
        """Iteration ``it``'s row of ``metrics.csv`` (before its evaluation)."""
        cost = self.now_cost()
        return {"iteration": it + 1, "stage": self.stage_of(it), "env_steps": (it + 1) * self.env_per_it,
                "agent_steps": (it + 1) * self.agent_per_it,
                "wall_seconds": round(cost["wall_seconds"], 2),
                "cpu_seconds": round(cost["cpu_seconds"], 2), "train_return": round(ret, 4),
                **{key: round(v, 6) for key, v in losses.items()}}

    def checkpoint_due(self) -> bool:
        """Whether ``checkpoint_seconds`` have passed since the last checkpoint."""
        return time.time() - self.last_ck >= self.cfg.checkpoint_seconds


def _checkpoint(plan: RunPlan, exp: Any, iteration: int) -> None:
    import torch

    state = exp.state_dict()  # the callback adds the optimisers and trims the buffer
    # Taken in on_train_end: BenchMARL counts the iteration, and anneals exploration,
    # right after it; the resume applies both (see train()).
    state["state"] = {**state["state"], "n_iters_performed": iteration}
    optimizers = state.pop("optimizers")
    save_checkpoint(plan.out / CHECKPOINT, {
        "config": plan.cfg.to_dict(), "iteration": iteration, "experiment": state,
        "optimizers": optimizers, "torch_rng": torch.get_rng_state(),
        "world": world_tensors(_env(exp).world), "rows": plan.rows, "cost": plan.now_cost()})
    atomic_write_csv(plan.out / "metrics.csv", plan.rows)
    plan.last_ck = time.time()


def _resume(plan: RunPlan, exp: Any, ck: dict[str, Any]) -> None:
    """Load a checked checkpoint into ``exp`` (a fresh experiment of the same config)."""
    from tensordict.nn import TensorDictSequential

    from baselines.marl_run import pad_buffer

    state = dict(ck["experiment"])
    state["optimizers"] = ck["optimizers"]
    for g in exp.replay_buffers:
        state[f"buffer_{g}"] = pad_buffer(state[f"buffer_{g}"])
    exp.load_state_dict(state)
    for policy in exp.group_policies.values():
        explore = policy[-1] if isinstance(policy, TensorDictSequential) else policy
        if hasattr(explore, "step"):  # the annealing step BenchMARL took after the checkpoint
            explore.step(plan.env_per_it)
    restore_world(_env(exp), ck["world"])
    exp.collector.reset()
    plan.rows, plan.cost = list(ck["rows"]), dict(ck["cost"])


def check_resume(saved: dict[str, Any], cfg: MarlConfig, where: Path) -> None:
    """``cfg`` must be the run ``saved`` recorded, but for :data:`RESUMABLE`; a refusal
    names every setting that differs."""
    now = cfg.to_dict()
    differ = sorted(k for k in set(saved) | set(now)
                    if k not in RESUMABLE and saved.get(k) != now.get(k))
    if differ:
        detail = "; ".join(f"{k}: run {saved.get(k)!r}, given {now.get(k)!r}" for k in differ)
        raise ValueError(f"{where}: the checkpoint's run has other settings ({detail:.400}); "
                         f"resume with the run's own settings (only {', '.join(RESUMABLE)} may change)")


def train(cfg: MarlConfig, out: str | Path, resume: bool = False, progress: bool = True,
          log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train ``cfg`` into the folder ``out`` (see the module docstring); returns the summary."""
    import numba
    import torch

    from baselines.marl_run import RunCallback, iteration_seed

    out = Path(out)
    numba.set_num_threads(1)
    torch.set_num_threads(cfg.threads)
    plan = RunPlan(cfg, out)
    ck = load_checkpoint(out / CHECKPOINT, plan.total) if resume else None
    if ck is not None:
        check_resume(ck["config"], cfg, out / CHECKPOINT)
    start = ck["iteration"] if ck else 0
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="benchmarl-") as scratch:
        callback = RunCallback(
            plan, evaluate=lambda e: evaluate_team(current_team(e, cfg), cfg.game_config(),
                                                   cfg.eval_episodes),
            checkpoint=lambda e, it: _checkpoint(plan, e, it),
            set_stage=lambda e, k: set_stage(e, cfg, plan.stages[k]))
        first = plan.stage_of(min(start, plan.total - 1))
        exp = make_experiment(cfg, plan.stages[first], scratch, [callback])
        if ck is not None:
            _resume(plan, exp, ck)
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2))
        # Iteration k starts from its own seed in every run, resumed or not (marl_run).
        exp.seed = iteration_seed(cfg.seed, start)
        plan.t0, plan.c0, plan.last_ck = time.time(), time.process_time(), time.time()
        if progress:
            from tqdm.auto import tqdm

            plan.bar = tqdm(total=plan.total * plan.agent_per_it, initial=start * plan.agent_per_it,
                            unit="agent-step", unit_scale=True, desc=plan.describe(first))
        with StopSignals() as stop, _quiet():
            plan.stop = stop
            try:
                exp.run()
            finally:
                if plan.bar is not None:
                    plan.bar.close()
        cost = plan.now_cost() if start < plan.total else plan.cost
        team = current_team(exp, cfg)
        weights = policy_weights(exp)
    return finish(plan, team, weights, cost)


@contextlib.contextmanager
def _quiet() -> Any:
    """BenchMARL's loop draws a bar of its own and prints a line on close: both go to the
    null device (the run's own bar was opened on the real stderr before)."""
    import os

    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null), \
            contextlib.redirect_stderr(null):
        yield


def finish(plan: RunPlan, team: MarlTeam, weights: list[Any], cost: dict[str, float]
           ) -> dict[str, Any]:
    """The run's files, in an order that a kill at any point can resume from: the model,
    ``summary.json``, ``metrics.csv``, ``reward.png``, then the checkpoint goes."""
    from baselines.marl_plot import plot_rewards

    cfg, out, game = plan.cfg, plan.out, plan.cfg.game_config()
    final = summarize(run_episodes(team, game, episodes=cfg.final_episodes, seed=EVAL_SEED,
                                   batch=500))
    training = {"algo": cfg.algo, "seed": cfg.seed, "env_steps": plan.total * plan.env_per_it,
                "agent_steps": plan.total * plan.agent_per_it,
                **{k: round(v, 2) for k, v in cost.items()}, "config": cfg.to_dict()}
    save_policy(out, weights, algo=cfg.algo, activation="tanh", act=cfg.action_rule, config=game,
                training=training)
    summary = {"algo": cfg.algo, "seed": cfg.seed, "eval_episodes": cfg.final_episodes,
               "eval_seed": EVAL_SEED, "team_seed": EVAL_SEED, "team_reward": final["team_reward"],
               "capture_rate": final["captured"], **{k: training[k] for k in
                                                      ("env_steps", "agent_steps", "wall_seconds",
                                                       "cpu_seconds")}}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    atomic_write_csv(out / "metrics.csv", plan.rows)
    plot_rewards(plan.rows, out / "reward.png", f"{cfg.algo.upper()} seed {cfg.seed}",
                 [plan.bounds[k] * plan.agent_per_it for k in range(1, len(plan.stages))])
    (out / CHECKPOINT).unlink(missing_ok=True)  # the run is complete: nothing left to resume
    return summary


__all__ = ["DEFAULT_AGENT_STEPS", "EVAL_SEED", "MEMORY_BUDGET", "MarlConfig", "RESUMABLE",
           "RunPlan", "check_marl_config", "check_memory", "check_resume", "current_team",
           "evaluate_team", "finish", "make_experiment", "n_iterations", "policy_weights", "train"]
