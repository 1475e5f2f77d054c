"""RLlib PPO with one policy shared by all predators: the RL route beyond one machine.

Stable-Baselines3 (:mod:`baselines.sb3_agents`) trains on one machine; RLlib
spreads the sampling over ``env_runners`` Ray actors, on a local Ray or on a
cluster (``ray_address``). The env is the PettingZoo ParallelEnv wrapped in
RLlib's ``ParallelPettingZooEnv``, every predator mapped to the one policy
``shared``.

- :func:`train` -- train, save the RLlib checkpoint in ``out/checkpoint`` and a
  ``out/rllib.json`` sidecar (game config, hyper-parameters, training cost).
- :func:`is_rllib_model` -- whether a path is such a folder (no Ray needed).
- :func:`load_policy` -- the saved policy as a
  :data:`~pursuit_env.evaluate.TeamPolicy`, so ``pursuit eval`` and ``pursuit
  compare`` score it like any team.

Ray and torch are imported only inside these functions; this module imports
without them. Each Ray worker runs numba and torch on one thread (see the
threads note in :mod:`baselines.sb3_agents`).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_common.atomic import atomic_write_text
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.evaluate import TeamPolicy

SIDECAR = "rllib.json"
CHECKPOINT = "checkpoint"
POLICY_ID = "shared"
ENV_NAME = "pursuit_env_parallel"

#: Default hyper-parameters, as close to the SB3 PPO defaults as RLlib allows.
DEFAULTS: dict[str, Any] = {
    "train_batch_size": 4000,   # env steps per iteration (x N agent-steps)
    "minibatch_size": 1280,     # agent-steps
    "num_epochs": 1,
    "lr": 3e-4,
    "gamma": 0.95,
    "lambda_": 0.95,
    "entropy_coeff": 0.01,
    "net_arch": [64, 64],
    # RLlib's own default: how long one sampling round waits for the env runners.
    # A round that times out returns no samples (0 agent-steps that iteration).
    "sample_timeout_s": 60.0,
}

#: Iterations in a row without a sampled agent-step before :func:`train` gives up.
MAX_STALLED_ITERATIONS = 3


class NoProgress(RuntimeError):
    """Training stopped: ``max_stalled_iterations`` iterations in a row sampled nothing."""

_THREAD_VARS = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _env_creator(env_config: dict[str, Any]) -> Any:
    """RLlib's env factory: the ParallelEnv of ``env_config`` (PursuitConfig fields)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import pursuit_env

    return ParallelPettingZooEnv(pursuit_env.parallel_env(**env_config))


def build_config(config: PursuitConfig, seed: int = 0, env_runners: int = 2,
                 **overrides: Any) -> tuple[Any, dict[str, Any]]:
    """``(PPOConfig, hyper-parameters)``: the ParallelEnv, one shared policy,
    ``env_runners`` sampling actors (0: sample in the driver).

    ``overrides`` replace entries of :data:`DEFAULTS`.
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    if isinstance(env_runners, bool) or not isinstance(env_runners, int) or env_runners < 0:
        raise ValueError(f"env_runners must be an integer >= 0, got {env_runners!r}")
    unknown = sorted(set(overrides) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown rllib option(s) {unknown}; allowed: {sorted(DEFAULTS)}")
    hp = {**DEFAULTS, **overrides}
    t = hp["sample_timeout_s"]
    if isinstance(t, bool) or not isinstance(t, int | float) or not 0 < t < 1e7:
        raise ValueError(f"sample_timeout_s must be a number of seconds > 0, got {t!r}")
    register_env(ENV_NAME, _env_creator)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=config.to_dict())
        .multi_agent(policies={POLICY_ID}, policy_mapping_fn=lambda agent_id, *a, **kw: POLICY_ID)
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1,
                     num_cpus_per_env_runner=1 if env_runners else 0,
                     sample_timeout_s=float(hp["sample_timeout_s"]))
        .training(train_batch_size_per_learner=int(hp["train_batch_size"]),
                  minibatch_size=int(hp["minibatch_size"]), num_epochs=int(hp["num_epochs"]),
                  lr=float(hp["lr"]), gamma=float(hp["gamma"]), lambda_=float(hp["lambda_"]),
                  entropy_coeff=float(hp["entropy_coeff"]))
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(hp["net_arch"]),
                                                   vf_share_layers=False))
        .debugging(seed=seed)
    ), hp


def train(timesteps: int, seed: int = 0, out: str | os.PathLike = "runs/rllib_ppo",
          config: PursuitConfig | None = None, env_runners: int = 2,
          ray_address: str | None = None, progress: bool = True,
          max_stalled_iterations: int = MAX_STALLED_ITERATIONS, **overrides: Any
          ) -> dict[str, Any]:
    """Train the shared PPO policy for at least ``timesteps`` agent-steps; save it in ``out``.

    Starts a local Ray (or joins ``ray_address``, e.g. ``"auto"``) unless one is
    running, with one numba / torch thread in every worker. Iterates
    ``Algorithm.train()`` until the agent-steps sampled reach ``timesteps``;
    saves ``out/checkpoint`` and ``out/rllib.json``. Returns the sidecar's content.

    Stops early, always stopping the algorithm and the Ray it started:

    - after ``max_stalled_iterations`` iterations in a row that sampled no
      agent-step (every sampling round hit ``sample_timeout_s``): raises
      :class:`NoProgress`, nothing saved;
    - on SIGINT or SIGTERM (main thread only): the current iteration ends, the
      checkpoint and sidecar are saved (``"interrupted"`` names the signal),
      then :class:`~pursuit_common.signals.RunInterrupted` is raised (exit code
      130 / 143). A second signal stops at once, without saving.
    """
    import ray

    from pursuit_common.signals import RunInterrupted, StopSignals

    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be an integer >= 1, got {timesteps!r}")
    if (isinstance(max_stalled_iterations, bool) or not isinstance(max_stalled_iterations, int)
            or max_stalled_iterations < 1):
        raise ValueError(f"max_stalled_iterations must be an integer >= 1, "
                         f"got {max_stalled_iterations!r}")
    cfg = config or PursuitConfig()
    algo_config, hp = build_config(cfg, seed, env_runners, **overrides)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = not ray.is_initialized()
    algo = None
    stop = StopSignals()
    agent_steps = env_steps = iterations = stalled = 0
    c0 = time.process_time()
    try:
        if started:
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": dict(_THREAD_VARS)})
        algo = algo_config.build_algo()
        # Our handlers over Ray's: a signal ends the iteration and saves, never aborts.
        stop.__enter__()
        t0 = time.perf_counter()
        while agent_steps < timesteps and not stop.requested:
            result = algo.train()
            iterations += 1
            runner = result.get("env_runners", {})
            before = agent_steps
            agent_steps = int(_total(runner.get("num_agent_steps_sampled_lifetime", agent_steps)))
            env_steps = int(_total(runner.get("num_env_steps_sampled_lifetime", env_steps)))
            stalled = stalled + 1 if agent_steps <= before else 0
            if progress:
                ret = runner.get("episode_return_mean", float("nan"))
                print(f"iteration {iterations}: {agent_steps:,} agent-steps, "
                      f"episode return (all predators) {ret:.1f}", flush=True)
            if stalled >= max_stalled_iterations and not stop.requested:
                raise NoProgress(
                    f"{stalled} iterations in a row sampled no agent-step (each sampling round "
                    f"waits sample_timeout_s={float(hp['sample_timeout_s']):g} s for the env "
                    f"runners): raise it (--sample-timeout, --set sample_timeout_s=...) or use "
                    f"fewer --env-runners on a loaded machine")
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ckpt = out / CHECKPOINT
        algo.save_to_path(str(ckpt.resolve()))
    finally:
        stop.__exit__()
        if algo is not None:
            _kill_env_runners(algo)
            algo.stop()
        if started:
            ray.shutdown()
    meta = {
        "engine": "rllib",
        "algo": "ppo",
        "config": cfg.to_dict(),
        "timesteps": timesteps,
        "agent_steps": agent_steps,
        "env_steps": env_steps,
        "iterations": iterations,
        "wall_seconds": round(wall, 3),
        # The driver's CPU time is the run's only with no sampling actors (their time is theirs).
        **({"cpu_seconds": round(cpu, 3)} if env_runners == 0 else {}),
        "seed": seed,
        "env_runners": env_runners,
        "hyperparameters": hp,
        "policy_id": POLICY_ID,
        "ray": ray.__version__,
    }
    signum = stop.requested
    if signum:
        import signal

        meta["interrupted"] = signal.Signals(signum).name
    atomic_write_text(out / SIDECAR, json.dumps(meta, indent=2) + "\n")
    if signum:
        raise RunInterrupted(f"stopped by {meta['interrupted']} after iteration {iterations} "
                             f"({agent_steps:,} agent-steps): saved {out}", signum)
    return meta


def _kill_env_runners(algo: Any) -> None:
    """Kill the remote env runners first: ``Algorithm.stop`` asks each to stop and waits,
    which blocks for as long as a runner is still busy with a timed-out sampling round.
    The runners hold nothing that is saved (the weights live in the learner)."""
    try:
        algo.env_runner_group._worker_manager.clear()  # ray.kill on every remote runner
    except Exception:  # noqa: BLE001 - another RLlib layout: fall back to algo.stop() alone
        pass


def _total(x: Any) -> float:
    """A lifetime counter that RLlib reports either as a number or per policy / agent."""
    if isinstance(x, dict):
        return float(sum(_total(v) for v in x.values()))
    return float(x)


def is_rllib_model(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a folder written by :func:`train` (or its ``rllib.json``)."""
    p = Path(path)
    if p.name == SIDECAR:
        p = p.parent
    return p.is_dir() and (p / SIDECAR).is_file() and (p / CHECKPOINT).is_dir()


def read_sidecar(path: str | os.PathLike) -> dict[str, Any]:
    """The ``rllib.json`` of a saved folder."""
    p = Path(path)
    p = p.parent if p.name == SIDECAR else p
    from pursuit_common.schema import read_json

    if not (p / SIDECAR).is_file():
        raise FileNotFoundError(f"no RLlib model at {p} (expected {p / SIDECAR})")
    return read_json(p / SIDECAR, kind=dict)


def training_cost(path: str | os.PathLike) -> dict[str, Any]:
    """``{"env_steps", "agent_steps", "wall_seconds"}`` of a saved model (and ``cpu_seconds``
    where recorded: only a run whose sampling stays in the driver, ``env_runners=0``)."""
    meta = read_sidecar(path)
    return {k: meta[k] for k in ("env_steps", "agent_steps", "wall_seconds", "cpu_seconds")
            if k in meta}


def config_of(path: str | os.PathLike) -> PursuitConfig:
    """The game config the model was trained on."""
    return PursuitConfig.from_dict(read_sidecar(path)["config"])


def load_policy(path: str | os.PathLike, config: PursuitConfig | None = None,
                deterministic: bool = False, seed: int = 0) -> TeamPolicy:
    """The saved shared policy as a team policy (needs ray and torch; starts no Ray).

    Loads only the policy's RLModule from the checkpoint. Sampling follows
    :func:`baselines.sb3_agents.load_policy`: the action distribution is
    sampled with uniforms keyed on each world's generator state (results do
    not depend on the batch size); ``deterministic=True`` takes the most likely
    action. ``config`` defaults to the training game; a game with another
    observation size raises ValueError.
    """
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.rl_module import RLModule

    from baselines.sb3_agents import _uniforms, limit_threads, sample_actions

    p = Path(path)
    p = p.parent if p.name == SIDECAR else p
    meta = read_sidecar(p)
    cfg = config or PursuitConfig.from_dict(meta["config"])
    trained = PursuitConfig.from_dict(meta["config"])
    if trained.obs_dim != cfg.obs_dim:
        raise ValueError(f"model {p} takes {trained.obs_dim} inputs but the game gives {cfg.obs_dim} "
                         f"(observation={cfg.observation!r}, sensor_range={cfg.sensor_range})")
    limit_threads()
    pid = meta.get("policy_id", POLICY_ID)
    module_dir = p / CHECKPOINT / "learner_group" / "learner" / "rl_module" / pid
    if not module_dir.is_dir():
        raise FileNotFoundError(f"{p}: no RLModule {pid!r} in the checkpoint (looked in {module_dir})")
    module = RLModule.from_checkpoint(str(module_dir.resolve()))
    module.eval()
    fallback = np.random.default_rng(seed)

    def rllib_team(obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        b, n = obs.shape[:2]
        with torch.no_grad():
            logits = module.forward_inference({Columns.OBS: torch.as_tensor(obs.reshape(b * n, -1))})
            logits = logits[Columns.ACTION_DIST_INPUTS]
        if deterministic:
            act = logits.argmax(dim=1).numpy()
        else:
            probs = torch.softmax(logits.double(), dim=1).numpy()
            act = sample_actions(probs, _uniforms(state, b, n, seed, fallback))
        return act.reshape(b, n).astype(np.int64)

    rllib_team.meta = meta  # type: ignore[attr-defined]
    return rllib_team


__all__ = ["DEFAULTS", "MAX_STALLED_ITERATIONS", "NoProgress", "build_config", "config_of",
           "is_rllib_model", "load_policy", "read_sidecar", "train", "training_cost"]
