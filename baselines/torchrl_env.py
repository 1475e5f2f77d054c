"""The pursuit game as a native batched TorchRL environment (B worlds per call).

``PursuitTorchEnv`` steps ``B`` worlds of :class:`~pursuit_env.core.BatchedPursuit`
per call and returns tensors shaped ``(B, N, ...)``, the way VMAS serves
TorchRL and BenchMARL: no per-agent Python dicts, no PettingZoo wrapper.

=====================  =======================================================
batch size             ``(B,)``: one entry per world
group                  ``"agents"``: the N predators (one shared policy)
``("agents", "observation")``  (B, N, D) float32 0/1, the game's observation
``("agents", "action")``       (B, N) int64 in 0..4 (``Categorical(5)``)
``("agents", "reward")``       (B, N, 1) float32 (``reward`` mode, below)
``"state"``            (B, S) float32, the global state for centralised critics
``done`` / ``terminated`` / ``truncated``  (B, 1) bool
=====================  =======================================================

Reward modes: ``"own"`` gives each predator its own reward (f1 + f2, the game's
definition); ``"team"`` gives every predator the world's mean reward that step
(shared credit: the per-agent return sums to the team reward / N). A
``capture_bonus`` adds ``capture_bonus / N`` to every predator for each step a
prey is encircled (the shaping the GA's curriculum uses, split evenly).

State: ``"prey_centred"`` (default) is the predator occupancy plane rolled so
that prey 0 sits at the centre (H * W values; the torus makes every prey
position equivalent, so the critic sees the game in the frame that matters),
then the prey plane in the same frame (H * W) and the episode's elapsed
fraction ``t / max_cycles`` (episodes end after a fixed number of steps, so the
value depends on the time left). ``"grid"`` is the unrolled planes plus time.

Seeding: after ``set_seed(s)`` the next reset places world ``b`` from ``(s, b)``
of the core's seed sequence, exactly as ``PursuitParallelEnv.reset(seed=s)``
places its world for ``b = 0`` (and ``run_episodes`` its episode ``b``); a
partial reset (a ``"_reset"`` mask) re-places only the masked worlds, the others
play on. Without a pending seed, worlds reset through ``"_reset"`` (auto-reset
after their episode) continue their own generator, as the ParallelEnv does on an
unseeded reset. ``_reset`` reports each world's real ``done`` /
``terminated`` / ``truncated``: False for the worlds it re-placed, where its
episode stands for a world a partial reset left running (so a finished world
outside the mask stays done). A held world (:meth:`PursuitTorchEnv.hold`) is
returned as it is by the next full reset, except that worlds whose episode is
over start their next one (continuing their generator): a reset never returns
a done world, as TorchRL requires.

Checks: by default every step checks the actions (shape, integers 0..4: a
value such as 99, ``2**40`` or a ``uint8`` 255 raises ValueError) and every
held world (:meth:`PursuitTorchEnv.hold`: this game's grid, robots and batch,
every robot on the grid, the grid marking exactly the robots) before the
compiled kernels read them. ``validate=False`` skips the per-step action check,
for a trusted training loop whose actions come from a ``Categorical(5)``
policy; a bad action then reaches the kernel unchecked (undefined behaviour,
possibly a crash). Held worlds are checked either way.

Needs torch and torchrl (the ``marl`` extra).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from pursuit_env import validate as V
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit, WorldState
from pursuit_env.world import NAMES

REWARD_MODES = ("own", "team")
STATE_MODES = ("prey_centred", "grid")
GROUP = "agents"


def state_dim(config: PursuitConfig, mode: str = "prey_centred") -> int:
    """Length of the global state vector of ``mode`` for ``config``."""
    h, w = config.shape
    return 2 * h * w + 1


def global_state(state: WorldState, config: PursuitConfig, mode: str = "prey_centred") -> np.ndarray:
    """The (B, S) float32 global state of every world (see the module docstring)."""
    if mode not in STATE_MODES:
        raise ValueError(f"state must be one of {STATE_MODES}, got {mode!r}")
    grid = state.grid
    b, h, w = grid.shape
    pred = (grid == 1)
    prey = (grid == 2)
    if mode == "prey_centred" and config.n_prey > 0:
        # Roll world b so that prey 0 lands on (h // 2, w // 2): index arithmetic, no loop.
        dr = (state.prey[:, 0, 0] - h // 2)[:, None]
        dc = (state.prey[:, 0, 1] - w // 2)[:, None]
        rows = (np.arange(h)[None, :] + dr) % h            # (B, H)
        cols = (np.arange(w)[None, :] + dc) % w            # (B, W)
        bi = np.arange(b)[:, None, None]
        pred = pred[bi, rows[:, :, None], cols[:, None, :]]
        prey = prey[bi, rows[:, :, None], cols[:, None, :]]
    out = np.empty((b, 2 * h * w + 1), np.float32)
    out[:, : h * w] = pred.reshape(b, -1)
    out[:, h * w: 2 * h * w] = prey.reshape(b, -1)
    out[:, -1] = state.t / float(config.max_cycles)
    return out


def _serial_core(config: PursuitConfig) -> BatchedPursuit:
    """A core that steps every batch on the calling thread.

    torch's OpenMP pool already uses the cores during training; numba's threaded
    kernels would contend with it (both spin on one OpenMP runtime unless the
    passive wait policy was set before torch loaded), which makes whole iterations
    several times slower. The serial kernels play the same game.
    """
    core = BatchedPursuit(config)
    core.parallel_min_worlds = sys.maxsize
    return core


class PursuitTorchEnv(EnvBase):
    """B pursuit worlds as one batched TorchRL env (see the module docstring).

    Args:
        n_worlds: the batch size B.
        config: the game (default :class:`PursuitConfig`).
        seed: seed of the first reset (``set_seed`` sets the next one).
        reward: ``"own"`` or ``"team"``.
        capture_bonus: reward per encircled step, split over the N predators.
        state: ``"prey_centred"`` or ``"grid"``.
        device: torch device of the returned tensors (the game runs on the CPU).
        validate: check every step's actions (default; see the module docstring).
    """

    batch_locked = True

    def __init__(self, n_worlds: int = 64, config: PursuitConfig | None = None, seed: int = 0,
                 reward: str = "team", capture_bonus: float = 0.0, state: str = "prey_centred",
                 device: Any = "cpu", validate: bool = True) -> None:
        if isinstance(n_worlds, bool) or not isinstance(n_worlds, int | np.integer) or n_worlds < 1:
            raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
        if config is not None and not isinstance(config, PursuitConfig):
            raise TypeError(f"config must be a PursuitConfig, got {type(config).__name__}")
        if reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {REWARD_MODES}, got {reward!r}")
        if state not in STATE_MODES:
            raise ValueError(f"state must be one of {STATE_MODES}, got {state!r}")
        bonus = float(capture_bonus)
        if not np.isfinite(bonus) or bonus < 0:
            raise ValueError(f"capture_bonus must be a finite number >= 0, got {capture_bonus!r}")
        super().__init__(device=device, batch_size=torch.Size([int(n_worlds)]))
        self.n_worlds = int(n_worlds)
        self.core = _serial_core(config or PursuitConfig())
        self.config = self.core.config
        self.reward_mode = reward
        self.capture_bonus = bonus
        self.state_mode = state
        self.validate = bool(validate)
        self._world: WorldState | None = None
        self._seed: int | None = V.check_seed(seed)
        self._make_specs()

    # -- specs -------------------------------------------------------------------
    def _make_specs(self) -> None:
        b, n, d = self.n_worlds, self.config.n_predators, self.config.obs_dim
        dev = self.device
        self.observation_spec = Composite(
            {GROUP: Composite({"observation": Bounded(0.0, 1.0, (b, n, d), dtype=torch.float32,
                                                      device=dev)}, shape=(b, n), device=dev),
             "state": Unbounded((b, state_dim(self.config, self.state_mode)), dtype=torch.float32,
                                device=dev)},
            shape=(b,), device=dev)
        self.action_spec = Composite(
            {GROUP: Composite({"action": Categorical(5, (b, n), dtype=torch.int64, device=dev)},
                              shape=(b, n), device=dev)},
            shape=(b,), device=dev)
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((b, n, 1), dtype=torch.float32, device=dev)},
                              shape=(b, n), device=dev)},
            shape=(b,), device=dev)
        self.done_spec = Composite(
            {k: Categorical(2, (b, 1), dtype=torch.bool, device=dev)
             for k in ("done", "terminated", "truncated")},
            shape=(b,), device=dev)

    @property
    def group_map(self) -> dict[str, list[str]]:
        """BenchMARL's group map: one group of all predators."""
        return {GROUP: [f"predator_{i}" for i in range(self.config.n_predators)]}

    def set_game(self, config: PursuitConfig) -> None:
        """Play ``config`` from the next step on (a curriculum's next stage).

        The new game must keep the shapes (grid, predators, prey, observation);
        running episodes continue under the new rules.
        """
        old = self.config
        keep = ("shape", "n_predators", "n_prey", "obs_dim")
        changed = [k for k in keep if getattr(config, k) != getattr(old, k)]
        if changed:
            raise ValueError(f"a stage may not change {changed} (the env's shapes)")
        self.core = _serial_core(config)
        self.config = config  # the running worlds go on under the new rules

    @property
    def world(self) -> WorldState | None:
        """The B worlds being played (None before the first reset)."""
        return self._world

    @world.setter
    def world(self, world: WorldState) -> None:
        # A world set from outside is checked as a held one: the kernels read it unchecked.
        self._check_world(world)
        self._world = world

    def hold(self, world: WorldState) -> None:
        """Adopt ``world`` (a restored checkpoint's): the next full reset returns it as it is.

        Raises ValueError unless ``world`` is a state of this env's game and
        batch (every array's shape and dtype, every robot on the grid, the grid
        marking exactly the robots), so no bad world reaches the kernels.
        """
        self._check_world(world)
        self._world = world
        self._held = True

    def _check_world(self, world: WorldState) -> None:
        if not isinstance(world, WorldState):
            raise TypeError(f"world must be a WorldState, got {type(world).__name__}")
        try:
            V.check_state(world, self.config, consistent=False)
        except ValueError as exc:
            raise ValueError(f"held world does not fit this env's game: {exc}") from None
        if world.n_worlds != self.n_worlds:
            raise ValueError(f"held world has {world.n_worlds} worlds, this env {self.n_worlds}")

    # -- TorchRL API -------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> int | None:
        self._seed = None if seed is None else V.check_seed(seed)
        return seed

    def _observation_td(self, terminated: np.ndarray, truncated: np.ndarray) -> TensorDict:
        obs = self.core.observe(self.world, validate=False)
        st = global_state(self.world, self.config, self.state_mode)
        term = torch.from_numpy(np.ascontiguousarray(terminated.reshape(-1, 1)))
        trunc = torch.from_numpy(np.ascontiguousarray(truncated.reshape(-1, 1)))
        return TensorDict(
            {GROUP: TensorDict({"observation": torch.from_numpy(obs)},
                               batch_size=(self.n_worlds, self.config.n_predators)),
             "state": torch.from_numpy(st),
             "done": term | trunc, "terminated": term, "truncated": trunc},
            batch_size=self.batch_size, device=self.device)

    def ended(self) -> tuple[np.ndarray, np.ndarray]:
        """``(terminated, truncated)`` (B,) bool of the current worlds, read from their state.

        As :meth:`~pursuit_env.core.BatchedPursuit.step` reports them: with
        ``end_on_capture`` a world whose last step encircled a prey is
        terminated; a world at ``max_cycles`` steps (and not terminated) is
        truncated; a fresh world is neither.
        """
        w = self.world
        if self.config.end_on_capture:
            term = (w.t > 0) & w.encircled.any(axis=1)
        else:
            term = np.zeros(w.n_worlds, np.bool_)
        return term, (w.t >= self.config.max_cycles) & ~term

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            raw = tensordict.get("_reset")
            if raw.numel() != self.n_worlds:
                raise ValueError(f"_reset must hold one flag per world ({self.n_worlds}), got "
                                 f"shape {tuple(raw.shape)}")
            mask = raw.reshape(self.n_worlds).cpu().numpy().astype(np.bool_)
        if getattr(self, "_held", False) and mask is None:
            self._held = False  # a restored world: observe it, do not re-place it ...
            over = np.logical_or(*self.ended())
            if over.any():  # ... except a finished episode: a reset never returns a done world
                self.core.reset_done(self._world, over, validate=False)
        elif self.world is None or (self._seed is not None and mask is None):
            # A fresh batch: world b from (seed, b) of the seed sequence.
            self._world = self.core.reset(seed=self._seed, n_worlds=self.n_worlds)
            self._seed = None
        elif self._seed is not None:
            # A seeded partial reset: only the masked worlds, each from (seed, b).
            fresh = self.core.reset(seed=self._seed, n_worlds=self.n_worlds)
            for name in NAMES:
                getattr(self.world, name)[mask] = getattr(fresh, name)[mask]
            self._seed = None
        else:
            # Re-place the masked worlds (all without a mask); each continues its generator.
            self.core.reset_done(self.world, np.ones(self.n_worlds, np.bool_) if mask is None else mask,
                                 validate=False)
        return self._observation_td(*self.ended())

    def _actions(self, tensordict: TensorDictBase) -> np.ndarray:
        """The (B, N) int64 actions of a step, checked unless ``validate=False``."""
        actions = tensordict.get((GROUP, "action"))
        want = (self.n_worlds, self.config.n_predators)
        if not self.validate:
            return actions.reshape(want).cpu().numpy().astype(np.int64)
        if not isinstance(actions, torch.Tensor) or actions.numel() != want[0] * want[1]:
            shape = tuple(actions.shape) if hasattr(actions, "shape") else type(actions).__name__
            raise ValueError(f"actions must be a {want} tensor of integers 0..4 (worlds, "
                             f"predators), got {shape}")
        if actions.dtype == torch.bool or actions.is_complex():
            raise ValueError(f"actions must be integers 0..4, got dtype {actions.dtype}")
        # numpy sees the exact values (uint8 255 stays 255, 2**40 stays 2**40): the core's
        # check names any value outside 0..4 before a kernel indexes with it.
        return self.core.check_actions(actions.reshape(want).cpu().numpy(), want[0])

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._world is None:
            raise RuntimeError("PursuitTorchEnv.step before reset(): call reset() first")
        a = self._actions(tensordict)
        self._world, out = self.core.step(self._world, a, inplace=True, validate=False)
        n = self.config.n_predators
        rew = out.rewards
        if self.reward_mode == "team":
            rew = np.repeat(rew.mean(axis=1, keepdims=True), n, axis=1)
        if self.capture_bonus:
            rew = rew + (self.capture_bonus / n) * out.encircled.sum(axis=1, keepdims=True)
        td = self._observation_td(out.terminated, out.truncated)
        td.get(GROUP).set("reward", torch.from_numpy(rew.astype(np.float32).reshape(
            self.n_worlds, n, 1)))
        return td


def game_of(env: EnvBase) -> PursuitTorchEnv:
    """The :class:`PursuitTorchEnv` inside TorchRL wrappers (``TransformedEnv`` ...)."""
    e = env
    for _ in range(16):
        if isinstance(e, PursuitTorchEnv):
            return e
        e = getattr(e, "base_env", None)
        if e is None:
            break
    raise TypeError(f"no PursuitTorchEnv inside {type(env).__name__}")


__all__ = ["PursuitTorchEnv", "REWARD_MODES", "STATE_MODES", "game_of", "global_state", "state_dim",
           ]
