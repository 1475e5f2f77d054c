"""Stable-Baselines3 agents (PPO, DQN) with one policy shared by all predators.

Every predator of every world is one slot of a vector env (see
:mod:`baselines.vec_env`), so a single network is trained on all predators'
experience and drives all of them at evaluation time.

- :func:`train` -- train PPO or DQN, save ``model.zip`` and a ``model.json``
  sidecar (algorithm, game config, hyper-parameters, training cost); with
  ``eval_every``, a ``metrics.csv`` of held-out evaluations during training.
- :func:`load_policy` -- a saved model as a :data:`~pursuit_env.evaluate.TeamPolicy`.

Threads (:func:`limit_threads`). torch runs on one thread per process, the
fastest setting on a 2-core machine for these small networks.
numba's parallel kernels are also held to one thread while a model trains or
plays: numba's ``omp`` threading layer and torch share one OpenMP runtime, and
their two thread pools spin against each other on 2 cores. Measured here
(PPO, 320 slots): torch 1 + numba 2 threads: ~1,700 agent-steps/s; torch 1 +
numba 1: ~50,000.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecMonitor

from baselines.checks import DEFAULTS, SIDECAR_SCHEMAS
from baselines.curriculum import Stage, parse_curriculum, stage_steps
from baselines.policies import policy_kwargs
from baselines.sb3_callbacks import TeamMetricsCallback, TqdmCallback
from baselines.schedules import LinearSchedules
from baselines.vec_env import VEC_ROUTES, make_vec_env
from pursuit_common.atomic import atomic_write_csv, atomic_write_text
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.evaluate import HELD_OUT_SEED, TeamPolicy
from pursuit_env.rng import GOLDEN, mix_array

ALGOS = ("ppo", "dqn")
_CLASSES = {"ppo": PPO, "dqn": DQN}

#: Training budget (agent-steps) when ``timesteps`` is not given.
DEFAULT_TIMESTEPS: dict[str, int] = {"ppo": 4_000_000, "dqn": 1_000_000}
#: Reward mode of the vector env when ``reward`` is not given.
DEFAULT_REWARD: dict[str, str] = {"ppo": "own", "dqn": "own"}
#: Curriculum when ``curriculum`` is not given (see :mod:`baselines.curriculum`).
DEFAULT_CURRICULUM: dict[str, str] = {"ppo": "none", "dqn": "none"}


def limit_threads(torch_threads: int = 1, numba_threads: int | None = 1) -> None:
    """One torch thread per process; numba's parallel kernels on ``numba_threads``.

    See the module docstring for why numba is limited too (``None`` leaves it).
    """
    import torch

    if numba_threads is not None:
        import numba

        numba.set_num_threads(max(1, min(numba_threads, numba.config.NUMBA_NUM_THREADS)))
    torch.set_num_threads(torch_threads)


def _check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise ValueError(f"algorithm must be one of {ALGOS}, got {algo!r}")
    return algo


#: Held-out evaluation during training (``eval_every``): the seed of ``pursuit eval`` and of the
#: MARL trainers' own evaluations, so the learning curves of every method meet the same episodes.
EVAL_SEED = HELD_OUT_SEED
#: Columns of ``metrics.csv`` (the MARL trainers' names for the same quantities).
METRICS_COLUMNS = ("iteration", "env_steps", "agent_steps", "wall_seconds", "cpu_seconds",
                   "eval_team_reward", "eval_capture_rate")


class HeldOutEvalCallback(BaseCallback):
    """Evaluate the live model on held-out episodes every ``every`` agent-steps; ``metrics.csv``.

    The evaluation runs when a rollout starts (the model has just been updated)
    once ``every`` more agent-steps have been collected, and once more at the
    end (:meth:`finish`). It plays ``episodes`` episodes of ``game`` from
    :data:`EVAL_SEED` (never a training world: those come from the run's own
    seed), the way ``pursuit eval`` plays the saved model. Each row, written
    atomically to ``path`` as it comes, holds :data:`METRICS_COLUMNS`;
    ``iteration`` counts the rollouts collected, and the wall and CPU seconds
    are those of the training process since ``clock`` (``(perf_counter,
    process_time)`` at the start of training). The evaluation uses no random
    state of the model, so the training itself is unchanged.
    """

    def __init__(self, algo: str, game: PursuitConfig, every: int, episodes: int,
                 path: str | os.PathLike, clock: tuple[float, float]) -> None:
        super().__init__()
        self.algo, self.game, self.every, self.episodes = algo, game, every, episodes
        self.path, self.clock = Path(path), clock
        self.rows: list[dict[str, Any]] = []
        self.next_at = every
        self.iteration = 0

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.model.num_timesteps >= self.next_at:
            self._evaluate()

    def _on_rollout_end(self) -> None:
        self.iteration += 1

    def finish(self) -> None:
        """The last evaluation, of the trained model (unless one was just made)."""
        if not self.rows or self.rows[-1]["agent_steps"] != self.model.num_timesteps:
            self._evaluate()

    def _evaluate(self) -> None:
        from pursuit_env.evaluate import run_episodes, summarize

        steps = int(self.model.num_timesteps)
        while self.next_at <= steps:
            self.next_at += self.every
        team = team_policy(self.model, self.algo)
        s = summarize(run_episodes(team, self.game, self.episodes, seed=EVAL_SEED))
        self.rows.append({"iteration": self.iteration, "env_steps": steps // self.game.n_predators,
                          "agent_steps": steps,
                          "wall_seconds": round(time.perf_counter() - self.clock[0], 3),
                          "cpu_seconds": round(time.process_time() - self.clock[1], 3),
                          "eval_team_reward": round(s["team_reward"]["mean"], 4),
                          "eval_capture_rate": round(s["captured"]["mean"], 4)})
        atomic_write_csv(self.path, self.rows)


_NOT_SB3 = ("n_worlds", "net_arch", "ent_coef_end", "learning_rate_end", "policy_inputs", "warm_start",
            "warm_start_episodes")


def _model_kwargs(algo: str, hp: dict[str, Any], n_sensor_bits: int = 16) -> dict[str, Any]:
    kw = {k: v for k, v in hp.items() if k not in _NOT_SB3}
    kw["policy_kwargs"] = policy_kwargs(hp["net_arch"], hp.get("policy_inputs", "all"), n_sensor_bits)
    return kw


def train(
    algo: str,
    timesteps: int | None = None,
    seed: int = 0,
    out: str | os.PathLike = "runs/baseline",
    vec: str = "native",
    config: PursuitConfig | None = None,
    progress: bool = True,
    tensorboard: bool = True,
    reward: str | None = None,
    curriculum: str | list[Any] | tuple[Stage, ...] | None = None,
    eval_every: int = 0,
    eval_episodes: int = 200,
    **overrides: Any,
) -> dict[str, Any]:
    """Train ``algo`` ("ppo" or "dqn") for ``timesteps`` agent-steps; save it in ``out``.

    ``timesteps``, ``reward`` and ``curriculum`` default to
    :data:`DEFAULT_TIMESTEPS`, :data:`DEFAULT_REWARD` and :data:`DEFAULT_CURRICULUM`.

    Writes ``out/model.zip``, ``out/model.json`` (the sidecar that
    :func:`load_policy` reads) and TensorBoard logs under ``out/tb``.
    ``overrides`` replace entries of :data:`DEFAULTS` (``n_worlds`` too).
    ``reward="team"`` trains on each world's mean reward (native route only).
    ``curriculum`` (see :func:`baselines.curriculum.parse_curriculum`) trains
    stage by stage on changed games, with ``timesteps`` split by the stages'
    fractions; ``config`` is the game the model is saved for.
    Agent-steps are SB3's ``num_timesteps``: one per predator per step;
    ``env_steps`` in the sidecar counts world steps (agent-steps / N);
    ``wall_seconds`` and ``cpu_seconds`` (the process's CPU time, every
    thread) cover the warm start and the training.
    ``eval_every`` > 0 evaluates the model on ``eval_episodes`` held-out
    episodes of ``config`` every so many agent-steps and at the end, into
    ``out/metrics.csv`` (:class:`HeldOutEvalCallback`); the training is the same
    with or without it. Returns the sidecar's content.
    """
    algo = _check_algo(algo)
    timesteps = DEFAULT_TIMESTEPS[algo] if timesteps is None else timesteps
    reward = DEFAULT_REWARD[algo] if reward is None else reward
    curriculum = DEFAULT_CURRICULUM[algo] if curriculum is None else curriculum
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be an integer >= 1, got {timesteps!r}")
    if vec not in VEC_ROUTES:
        raise ValueError(f"vec must be one of {VEC_ROUTES}, got {vec!r}")
    for name, value, low in (("eval_every", eval_every, 0), ("eval_episodes", eval_episodes, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    unknown = sorted(set(overrides) - set(DEFAULTS[algo]))
    if unknown:
        raise ValueError(f"unknown {algo} option(s) {unknown}; allowed: {sorted(DEFAULTS[algo])}")
    cfg = config or PursuitConfig()
    hp = {**DEFAULTS[algo], **overrides}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    limit_threads()
    from baselines.warmstart import WARM_STARTS

    if algo == "ppo" and hp["warm_start"] not in WARM_STARTS:
        raise ValueError(f"warm_start must be one of {WARM_STARTS}, got {hp['warm_start']!r}")
    stages = parse_curriculum(curriculum)
    if any(s.capture_bonus is not None for s in stages):
        raise ValueError("curriculum: capture_bonus is a stage key of the GA and the MARL trainers "
                         "(mappo, ippo, qmix); PPO and DQN have no capture bonus")
    if any(s.config(cfg).obs_dim != cfg.obs_dim or s.config(cfg).n_predators != cfg.n_predators
           for s in stages):
        raise ValueError("curriculum stages must keep n_predators, observation and sensor_range")
    model: Any = None
    env: Any = None
    warm: dict[str, float] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    held_out = (HeldOutEvalCallback(algo, cfg, eval_every, eval_episodes, out / "metrics.csv",
                                    (t0, c0)) if eval_every else None)
    schedules = LinearSchedules(timesteps, (hp.get("ent_coef", 0.0), hp.get("ent_coef_end")),
                                (hp["learning_rate"], hp.get("learning_rate_end")))
    for k, (stage, steps) in enumerate(zip(stages, stage_steps(timesteps, stages), strict=True)):
        if steps < 1:
            continue
        if env is not None:
            env.close()
        env = VecMonitor(make_vec_env(vec, int(hp["n_worlds"]), stage.config(cfg), seed + k,
                                      reward=stage.reward or reward))
        if model is None:
            model = _CLASSES[algo](
                "MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                tensorboard_log=str(out / "tb") if tensorboard else None,
                **_model_kwargs(algo, hp, cfg.n_sensor_bits),
            )
            if hp.get("warm_start", "none") != "none":
                from baselines.warmstart import warm_start

                warm = warm_start(model, hp["warm_start"], stage.config(cfg),
                                  episodes=int(hp["warm_start_episodes"]), seed=seed,
                                  reward=stage.reward or reward)
        else:
            model.set_env(env)
        callbacks = [TqdmCallback(steps, disable=not progress), TeamMetricsCallback(cfg.n_predators)]
        if algo == "ppo":
            callbacks.append(schedules)
        if held_out is not None:
            callbacks.append(held_out)
        model.learn(total_timesteps=steps, callback=CallbackList(callbacks), tb_log_name=algo,
                    reset_num_timesteps=model.num_timesteps == 0)
    if held_out is not None:
        held_out.finish()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    model_path = out / "model.zip"
    tmp_model = out / ".model.tmp.zip"
    model.save(tmp_model)  # then rename: a killed run never leaves a half-written model
    os.replace(tmp_model, model_path)
    import stable_baselines3

    meta = {
        "algo": algo,
        "config": cfg.to_dict(),
        "timesteps": timesteps,
        "agent_steps": int(model.num_timesteps),
        "env_steps": int(model.num_timesteps) // cfg.n_predators,
        "wall_seconds": round(wall, 3),
        "cpu_seconds": round(cpu, 3),
        "seed": seed,
        "vec": vec,
        "reward": reward,
        "curriculum": [s.to_dict() for s in stages],
        **({"warm_start": warm} if warm else {}),
        **({"eval": {"every": eval_every, "episodes": eval_episodes, "seed": EVAL_SEED}}
           if eval_every else {}),
        "hyperparameters": hp,
        "stable_baselines3": stable_baselines3.__version__,
    }
    atomic_write_text(sidecar_path(model_path), json.dumps(meta, indent=2) + "\n")
    env.close()
    return meta


def sidecar_path(model_path: str | os.PathLike) -> Path:
    """``model.zip`` -> ``model.json``."""
    p = Path(model_path)
    return p.with_suffix(".json")


def resolve_model_path(path: str | os.PathLike) -> Path:
    """A ``.zip`` file, or a training ``--out`` directory holding ``model.zip``."""
    p = Path(path)
    if p.is_dir():
        p = p / "model.zip"
    if not p.exists():
        raise FileNotFoundError(f"no saved model at {p}")
    return p


def read_sidecar(path: str | os.PathLike) -> dict[str, Any]:
    """The sidecar of a saved model (``{}`` if there is none), checked against its
    algorithm's schema (:func:`baselines.checks.sidecar_schema`)."""
    from pursuit_common import schema as S

    sc = sidecar_path(resolve_model_path(path))
    if not sc.exists():
        return {}
    d = S.read_json(sc, kind=dict)
    algo = d.get("algo") if isinstance(d.get("algo"), str) else None
    return S.check(d, SIDECAR_SCHEMAS.get(algo, SIDECAR_SCHEMAS[None]), str(sc))


def load_model(path: str | os.PathLike, trust: bool = False) -> tuple[Any, dict[str, Any]]:
    """Load a saved SB3 model and its sidecar, never unpickling the zip's entries.

    The algorithm, spaces and policy come from the sidecar ``model.json``
    (see :mod:`baselines.model_files`); a zip without one is refused unless
    ``trust`` (then SB3's own loader runs, PPO and DQN tried in turn).
    """
    from baselines.model_files import safe_load

    p = resolve_model_path(path)
    meta = read_sidecar(p)
    if not isinstance(meta, dict):
        raise ValueError(f"{sidecar_path(p)} must hold a JSON object")
    limit_threads()
    return safe_load(p, meta, trust=trust)


def _uniforms(state: WorldState | None, n_worlds: int, n: int, seed: int,
              fallback: np.random.Generator) -> np.ndarray:
    """(B, N) uniforms keyed on each world's generator state and clock (batch-size free)."""
    if state is None:
        return fallback.random((n_worlds, n))
    with np.errstate(over="ignore"):
        key = mix_array(state.rng ^ mix_array(state.t.astype(np.uint64) * GOLDEN + np.uint64(seed % 2**63)))
        z = mix_array(key[:, None] + np.arange(1, n + 1, dtype=np.uint64)[None, :] * GOLDEN)
    return (z >> np.uint64(11)).astype(np.float64) / float(2**53)


def sample_actions(probs: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """One action per row of ``probs`` (K, A) by inverse CDF on ``uniforms`` (K or (B, N)).

    The shared sampler of the RL teams: with the batch-independent uniforms of
    ``_uniforms`` a world's actions do not depend on the batch it is played in.
    """
    u = np.asarray(uniforms, np.float64).reshape(-1, 1)
    cdf = np.cumsum(probs, axis=1)
    return np.minimum((cdf < u * cdf[:, -1:]).sum(axis=1), probs.shape[1] - 1)


def load_policy(path: str, config: PursuitConfig, deterministic: bool = False,
                seed: int = 0, trust: bool = False) -> TeamPolicy:
    """A saved SB3 model as a team policy: the shared network drives every predator.

    PPO, by default, samples its action distribution -- the stochastic policy
    it was trained to optimise; for a homogeneous team that randomness is also
    what breaks the symmetry between robots that see the same thing (the
    most-likely action scores lower, see docs/baselines.md). The uniforms are
    keyed on each world's generator state, so results do not depend on the
    batch size. ``deterministic=True`` takes PPO's most likely action. DQN
    always takes the largest Q-value. Raises ValueError if the model's
    observation size does not match ``config``. ``trust``: see :func:`load_model`.
    """
    model, meta = load_model(path, trust=trust)
    dim = int(np.prod(model.observation_space.shape))
    if dim != config.obs_dim:
        raise ValueError(f"model {path} takes {dim} inputs but the game gives {config.obs_dim} "
                         f"(observation={config.observation!r}, sensor_range={config.sensor_range})")
    sb3_team = team_policy(model, meta.get("algo", "ppo"), deterministic, seed)
    sb3_team.meta = meta  # type: ignore[attr-defined]
    return sb3_team


def team_policy(model: Any, algo: str, deterministic: bool = False, seed: int = 0) -> TeamPolicy:
    """The live network of an SB3 ``model`` as a team policy (see :func:`load_policy`).

    The policy reads the model's current weights at every call, so the
    held-out evaluations during training (:class:`HeldOutEvalCallback`) play
    the model as it is at that moment, exactly as a saved copy would play.
    """
    import torch

    policy = model.policy
    fallback = np.random.default_rng(seed)

    def sb3_team(obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        b, n = obs.shape[:2]
        x = torch.as_tensor(obs.reshape(b * n, -1))
        was_training = policy.training
        policy.set_training_mode(False)
        try:
            with torch.no_grad():
                if algo == "dqn":
                    act = policy.q_net(x).argmax(dim=1).numpy()
                elif deterministic:
                    act = policy.get_distribution(x).distribution.probs.argmax(dim=1).numpy()
                else:
                    probs = policy.get_distribution(x).distribution.probs.numpy().astype(np.float64)
                    act = sample_actions(probs, _uniforms(state, b, n, seed, fallback))
        finally:
            policy.set_training_mode(was_training)
        return act.reshape(b, n).astype(np.int64)

    return sb3_team


def training_cost(path: str | os.PathLike) -> dict[str, Any]:
    """``{"env_steps", "agent_steps", "wall_seconds", "cpu_seconds"}`` of a saved model, from
    its sidecar (``cpu_seconds`` only where recorded)."""
    meta = read_sidecar(path)
    return {k: meta[k] for k in ("env_steps", "agent_steps", "wall_seconds", "cpu_seconds")
            if k in meta}


def config_of(path: str | os.PathLike) -> PursuitConfig | None:
    """The game config a model was trained on (from its sidecar), if recorded."""
    meta = read_sidecar(path)
    return PursuitConfig.from_dict(meta["config"]) if "config" in meta else None


__all__ = ["ALGOS", "DEFAULTS", "DEFAULT_CURRICULUM", "DEFAULT_REWARD", "DEFAULT_TIMESTEPS",
           "EVAL_SEED", "METRICS_COLUMNS", "HeldOutEvalCallback", "load_model", "load_policy",
           "read_sidecar", "limit_threads", "team_policy", "train", "training_cost"]
