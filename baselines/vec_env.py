"""Stable-Baselines3 vector envs over the pursuit game: native and SuperSuit.

Both put one predator in each slot of the vector env, so one SB3 policy is
shared by every predator ("parameter sharing"). Slots are world-major: world
``b``, predator ``i`` is slot ``b * N + i``.

- :class:`PursuitVecEnv` -- native: steps all worlds at once through the
  batched numba core (:class:`~pursuit_env.core.BatchedPursuit`), no per-agent
  Python dicts. Requires stable-baselines3 (imported with this module).
- :func:`make_supersuit_vec_env` -- the standard route: the PettingZoo
  ``ParallelEnv`` through ``supersuit.pettingzoo_env_to_vec_env_v1`` and
  ``supersuit.concat_vec_envs_v1``.

Seeding. With ``seed_scheme="sequence"`` (default) world ``b`` starts from
``(seed, b)`` of the core's seed sequence, the same placements as
:func:`~pursuit_env.evaluate.run_episodes` episode ``b``. With
``seed_scheme="concat"`` world ``b`` is seeded like SuperSuit's
``ConcatVecEnv.reset(seed)`` seeds its ``b``-th env: a one-world env reset with
``seed + b``. After an episode ends each world re-places itself from its own
generator, exactly as the ``ParallelEnv`` does on an unseeded reset, so under
``"concat"`` both routes give identical observations and rewards for identical
actions, episode after episode.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from pursuit_env import rng as K
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit, WorldState, world_info

SEED_SCHEMES = ("sequence", "concat")
VEC_ROUTES = ("native", "supersuit")
REWARD_MODES = ("own", "team")


def _check_n_worlds(n_worlds: Any) -> int:
    if isinstance(n_worlds, bool) or not isinstance(n_worlds, int | np.integer) or n_worlds < 1:
        raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
    return int(n_worlds)


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


class PursuitVecEnv(VecEnv):
    """All predators of ``n_worlds`` worlds as one SB3 ``VecEnv`` (see module docstring).

    Args:
        n_worlds: number of worlds B; ``num_envs = B * n_predators``.
        config: the game's rules (default :class:`PursuitConfig`).
        seed: seed of the first reset (``VecEnv.seed`` sets the next one).
        seed_scheme: ``"sequence"`` or ``"concat"`` (see module docstring).
        reward: ``"own"`` (default, the game's per-predator reward) or
            ``"team"`` (every predator of a world gets the world's mean
            reward that step: shared credit, an option for learners).
        bootstrap_truncated: mark the ``max_cycles`` end with
            ``info["TimeLimit.truncated"] = True`` so that SB3 bootstraps the
            value there, as for a time limit. Default False: the episode is
            the robots' whole "life time" and the objective is its 20-step
            reward sum, so the end is final (as on the SuperSuit route, which
            never sets the key). True also costs SB3 one value pass per slot
            at every episode end.

    At the end of a world's episode, every slot of that world gets
    ``info["terminal_observation"]`` and the episode metrics
    (``team_reward``, ``captured_steps``, ``capture_events``,
    ``first_capture_step``); the returned observation is already the next
    episode's first one.
    """

    def __init__(self, n_worlds: int, config: PursuitConfig | None = None, seed: int = 0,
                 seed_scheme: str = "sequence", bootstrap_truncated: bool = False,
                 reward: str = "own") -> None:
        if seed_scheme not in SEED_SCHEMES:
            raise ValueError(f"seed_scheme must be one of {SEED_SCHEMES}, got {seed_scheme!r}")
        if reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {REWARD_MODES}, got {reward!r}")
        self.reward_mode = reward
        self.n_worlds = _check_n_worlds(n_worlds)
        self.core = BatchedPursuit(config or PursuitConfig())
        self.config = self.core.config
        self.n_predators = self.config.n_predators
        self.seed_scheme = seed_scheme
        self.bootstrap_truncated = bool(bootstrap_truncated)
        self.render_mode = None
        self._next_seed: int | None = _check_seed(seed)
        self.world: WorldState | None = None
        self._actions: np.ndarray | None = None
        self._obs = np.empty((self.n_worlds, self.n_predators, self.config.obs_dim), np.float32)
        obs_space = spaces.Box(0.0, 1.0, (self.config.obs_dim,), np.float32)
        super().__init__(self.n_worlds * self.n_predators, obs_space, spaces.Discrete(5))

    # -- seeding and reset -------------------------------------------------------
    def _rng_for(self, seed: int) -> np.ndarray:
        if self.seed_scheme == "sequence":
            return K.seed_worlds(seed % 2**63, self.n_worlds, 0)
        return np.concatenate([K.seed_worlds((seed + b) % 2**63, 1, 0) for b in range(self.n_worlds)])

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next :meth:`reset` (``None``: continue each world's generator)."""
        self._next_seed = None if seed is None else _check_seed(seed)
        return [self._next_seed] * self.num_envs

    def reset(self) -> np.ndarray:
        """Start a fresh episode in every world; returns (num_envs, obs_dim) observations."""
        if self._next_seed is not None:
            rng = self._rng_for(self._next_seed)
            self._next_seed = None
        elif self.world is not None:
            rng = self.world.rng.copy()
        else:  # seed(None) before the first reset: draw from the OS
            rng = self._rng_for(int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1))
        self.world = self.core.start(rng)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.core.observe(self.world, self._obs, validate=False).reshape(self.num_envs, -1).copy()

    # -- stepping ----------------------------------------------------------------
    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of every slot (num_envs integers 0..4)."""
        a = np.asarray(actions)
        if a.size != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions (one per slot), got shape {a.shape}")
        self._actions = a.reshape(self.n_worlds, self.n_predators)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every world; auto-reset the ones whose episode ended."""
        if self.world is None or self._actions is None:
            raise RuntimeError("step_wait() called before reset() and step_async()")
        state, out = self.core.step(self.world, self._actions, inplace=True)
        self._actions = None
        n = self.n_predators
        obs = self.core.observe(state, self._obs, validate=False)
        if self.reward_mode == "team":
            rewards = np.repeat(out.rewards.mean(axis=1), n).astype(np.float32)
        else:
            rewards = out.rewards.reshape(-1).copy()
        done_w = out.terminated | out.truncated
        dones = np.repeat(done_w, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done_w.any():
            ended = np.flatnonzero(done_w)
            for b in ended:
                m = world_info(state, b)
                del m["encircled"]  # the episode's metrics only (as SB3's monitor reads them)
                for i in range(n):
                    info = infos[b * n + i]
                    info.update(m)
                    info["terminal_observation"] = obs[b, i].copy()
                    if self.bootstrap_truncated:
                        info["TimeLimit.truncated"] = bool(out.truncated[b])
            self.core.reset_done(state, done_w, validate=False)
            obs = self.core.observe(state, self._obs, validate=False)
        return obs.reshape(self.num_envs, -1).copy(), rewards, dones, infos

    # -- the rest of the VecEnv API ----------------------------------------------
    def close(self) -> None:
        """Nothing to release."""

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int | np.integer):
            return [int(indices)]
        return list(indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The attribute of this env, once per requested slot."""
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of this env (shared by all slots)."""
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of this env once and report its result for each slot."""
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No slot is wrapped in a Gymnasium wrapper."""
        return [False] * len(self._indices(indices))


class _SeedableSuperSuit(VecEnvWrapper):
    """SuperSuit's SB3 wrapper with SB3-style seeding.

    ``SB3VecEnvWrapper.seed`` reaches ``ConcatVecEnv``, which has no ``seed``;
    this stores the seed and passes it to ``ConcatVecEnv.reset(seed=...)`` at
    the next reset (env ``b`` then resets with ``seed + b``).
    """

    def __init__(self, venv: VecEnv, seed: int | None) -> None:
        self.render_mode = None
        super().__init__(venv)
        self._next_seed = seed

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        if attr_name == "render_mode":  # ConcatVecEnv has no get_attr
            n = self.num_envs if indices is None else len(list(np.atleast_1d(indices)))
            return [None] * n
        return super().get_attr(attr_name, indices)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._next_seed = seed
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        inner = self.venv  # supersuit's SB3VecEnvWrapper
        obs, inner.reset_infos = inner.venv.reset(seed=self._next_seed)
        self._next_seed = None
        self.reset_infos = inner.reset_infos
        return obs

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        return self.venv.step_wait()


def _without_reset_infos(par: Any) -> Any:
    """``par`` with empty reset infos. SuperSuit's vector env merges the next
    episode's reset infos over the last step's infos at an auto-reset, which
    would replace the finished episode's metrics with the new one's zeros."""
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class _NoResetInfos(BaseParallelWrapper):
        def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
            obs, _ = self.env.reset(seed=seed, options=options)
            return obs, {a: {} for a in obs}

    return _NoResetInfos(par)


def make_supersuit_vec_env(n_worlds: int, config: PursuitConfig | None = None,
                           seed: int | None = 0) -> VecEnv:
    """The standard SuperSuit route: ParallelEnv -> MarkovVectorEnv -> ConcatVecEnv -> SB3.

    ``num_envs = n_worlds * n_predators``; slot ``b * N + i`` is predator ``i``
    of the ``b``-th copy. Truncations are reported as plain dones.
    """
    import supersuit as ss

    from pursuit_env.parallel import PursuitParallelEnv

    n_worlds = _check_n_worlds(n_worlds)
    par = _without_reset_infos(PursuitParallelEnv(config=config or PursuitConfig()))
    venv = ss.pettingzoo_env_to_vec_env_v1(par)
    venv = ss.concat_vec_envs_v1(venv, n_worlds, num_cpus=0, base_class="stable_baselines3")
    return _SeedableSuperSuit(venv, None if seed is None else _check_seed(seed))


def make_vec_env(route: str, n_worlds: int, config: PursuitConfig | None = None,
                 seed: int = 0, reward: str = "own") -> VecEnv:
    """``route`` is ``"native"`` (:class:`PursuitVecEnv`) or ``"supersuit"``.

    ``reward="team"`` exists on the native route only.
    """
    if route == "native":
        return PursuitVecEnv(n_worlds, config, seed, reward=reward)
    if reward != "own":
        raise ValueError("reward='team' needs the native vec env (--vec native)")
    if route == "supersuit":
        return make_supersuit_vec_env(n_worlds, config, seed)
    raise ValueError(f"vec must be one of {VEC_ROUTES}, got {route!r}")


def throughput(venv: VecEnv, steps: int, seed: int = 0) -> float:
    """Agent-steps per second of ``venv`` under uniformly random actions (no learning)."""
    rng = np.random.default_rng(seed)
    venv.reset()
    actions = rng.integers(0, 5, size=(steps, venv.num_envs))
    t0 = time.perf_counter()
    for k in range(steps):
        venv.step(actions[k])
    return steps * venv.num_envs / (time.perf_counter() - t0)
