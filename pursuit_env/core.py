"""The batched core: B independent pursuit worlds as arrays, stepped at once.

This is the single source of truth for the game's rules; the PettingZoo env,
the Gymnasium view, the GA and the RL baselines all step through it.

The world state is one small dataclass of arrays (:class:`WorldState`); ``step``
is a function of ``(state, actions)`` whose randomness (the predators' move
order) comes from a per-world generator stored *in* the state, so a copied state
replays identically and a checkpointed run resumes exactly.

Example::

    core = BatchedPursuit(PursuitConfig())
    state = core.reset(seed=0, n_worlds=1024)
    obs = core.observe(state)                    # (1024, 20, 32) float32
    state, out = core.step(state, actions)       # actions: (1024, 20) ints 0..4
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pursuit_env import kernels as K
from pursuit_env import validate as V
from pursuit_env import world as WORLD
from pursuit_env.config import PursuitConfig
from pursuit_env.geometry import PREDATOR, PREY


class _WorldStateMethods:
    """What every world record can do (the fields come from :data:`pursuit_env.world.FIELDS`)."""

    @property
    def n_worlds(self) -> int:
        """Number of worlds B."""
        return int(self.predators.shape[0])

    def copy(self) -> WorldState:
        """A deep copy (arrays copied)."""
        return WorldState(**{name: getattr(self, name).copy() for name in WORLD.NAMES})

    def world(self, b: int) -> WorldState:
        """World ``b`` alone, as a batch of one (a copy)."""
        return WorldState(**{name: getattr(self, name)[b : b + 1].copy() for name in WORLD.NAMES})


#: State of B worlds, one array per field of :data:`pursuit_env.world.FIELDS` (index 0 of
#: every array is the world).
WorldState = dataclasses.make_dataclass(
    "WorldState", [(f.name, np.ndarray) for f in WORLD.FIELDS], bases=(_WorldStateMethods,))
WorldState.__module__ = __name__
WorldState.__doc__ = ("State of B worlds. Index 0 of every array is the world.\n\n"
                      "    Attributes:\n" + WORLD.field_docs())


@dataclass
class StepOutput:
    """What one batched step returns besides the new state.

    Attributes:
        rewards: (B, N) float32 per-predator rewards.
        adjacent: (B, N) bool, predator beside a prey after the step (f1).
        encircled: (B, M) bool, each prey's status after the step.
        terminated: (B,) bool, ended by capture (only with ``end_on_capture``).
        truncated: (B,) bool, reached ``max_cycles``.
    """

    rewards: np.ndarray
    adjacent: np.ndarray
    encircled: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


#: The world's keys of an env's info dict (``world_info``), after the agent's own ``adjacent``.
WORLD_INFO_KEYS = ("encircled", "team_reward", "captured_steps", "capture_events",
                   "first_capture_step")


def world_info(state: WorldState, b: int = 0, encircled: bool | None = None) -> dict[str, Any]:
    """World ``b``'s part of an info dict (:data:`WORLD_INFO_KEYS`), as Python scalars: any
    prey encircled (``encircled`` if given), the episode's metrics so far. The one builder
    of the envs' and the vector env's info."""
    return {"encircled": bool(state.encircled[b].any()) if encircled is None else encircled,
            "team_reward": float(state.team_reward[b]),
            "captured_steps": int(state.captured_steps[b]),
            "capture_events": int(state.capture_events[b]),
            "first_capture_step": int(state.first_capture[b])}


def _as_cells(name: str, value: Any, count: int, shape: tuple[int, int]) -> np.ndarray:
    """Validate a list of ``count`` cells ``[row, col]`` inside a grid of ``shape``."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - ragged input
        raise ValueError(f"{name} must be a list of [row, col] pairs: {exc}") from None
    if arr.size == 0:
        if count == 0:
            return np.zeros((0, 2), dtype=np.int64)
        raise ValueError(f"{name} must hold exactly {count} cells, got 0")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must be a list of [row, col] pairs, got shape {arr.shape}")
    if arr.shape[0] != count:
        raise ValueError(f"{name} must hold exactly {count} cells, got {arr.shape[0]}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must hold integer cells, got dtype {arr.dtype}")
    h, w = shape
    bad = (arr[:, 0] < 0) | (arr[:, 0] >= h) | (arr[:, 1] < 0) | (arr[:, 1] >= w)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}[{i}] = {arr[i].tolist()} is outside the grid: rows 0..{h - 1}, cols 0..{w - 1}"
        )
    return arr.astype(np.int64)


class BatchedPursuit:
    """The pursuit game over B worlds at once (see module docstring).

    Attributes:
        parallel_min_worlds: batches of at least this many worlds are stepped and
            observed by the multi-threaded kernels, smaller ones on the calling
            thread (a thread team costs more than it saves on a few worlds, and
            far more when the CPUs are oversubscribed). The result is the same
            either way; set it per instance to tune.
    """

    parallel_min_worlds: int = 32

    def __init__(self, config: PursuitConfig | None = None, **options: Any) -> None:
        if config is None:
            config = PursuitConfig(**options)
        elif not isinstance(config, PursuitConfig):
            raise TypeError(f"config must be a PursuitConfig or None, got "
                            f"{type(config).__name__} {config!r:.40}")
        elif options:
            config = config.replace(options)
        self.config = config
        self._token = object()  # marks the states this core made or stepped (see _check)
        self.rules = K.rules(config)
        self.geometry = K.Geometry(*self.rules[:6])

    # -- reset -----------------------------------------------------------------
    def reset(
        self,
        seed: int | None = None,
        n_worlds: int = 1,
        predators: Any = None,
        prey: Any = None,
        world_offset: int = 0,
    ) -> WorldState:
        """Start ``n_worlds`` fresh episodes.

        Args:
            seed: int in ``0..2**63 - 1``; world ``b`` draws from ``(seed, world_offset + b)``
                alone. ``None`` draws a seed from the OS.
            n_worlds: batch size B >= 1.
            predators, prey: optional explicit cells, ``[[r, c], ...]`` of length
                N and M; shared by every world. Given together or not at all.
            world_offset: index of the first world in the seed's sequence.
        """
        if isinstance(n_worlds, bool) or not isinstance(n_worlds, int | np.integer) or n_worlds < 1:
            raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0] >> 1)
        seed = V.check_seed(seed)
        world_offset = V.check_seed(world_offset, "world_offset")
        rng = K.seed_worlds(seed, int(n_worlds), world_offset)
        return self.start(rng, predators, prey)

    def start(self, rng: np.ndarray, predators: Any = None, prey: Any = None) -> WorldState:
        """Start one episode per generator state in ``rng`` (B,) uint64 (not copied).

        The worlds draw their placement from these generators and go on
        drawing from them: this is how an env continues its random stream
        from one episode to the next, and how the GA's replays meet exactly
        the episodes it scored. ``predators``/``prey`` as in :meth:`reset`.
        """
        cfg = self.config
        rng = np.ascontiguousarray(rng)
        if rng.dtype != np.uint64 or rng.ndim != 1 or len(rng) < 1:
            raise ValueError(f"rng must be a non-empty 1-D uint64 array, got {rng.dtype} {rng.shape}")
        b, n, m = rng.shape[0], cfg.n_predators, cfg.n_prey
        h, w = cfg.shape
        state = WorldState(**WORLD.new_arrays(b, n, m, h, w))
        state.rng = rng
        if predators is None and prey is None:
            K.start_worlds(np.ones(b, np.bool_), WORLD.view(state), self.rules)
            return self._own(state)
        if predators is None or prey is None:
            raise ValueError("options 'predators' and 'prey' must be given together")
        p = _as_cells("predators", predators, n, (h, w))
        q = _as_cells("prey", prey, m, (h, w))
        cells = [tuple(x) for x in np.concatenate([p, q]).tolist()]
        if len(set(cells)) != len(cells):
            dup = next(c for c in cells if cells.count(c) > 1)
            raise ValueError(f"predators and prey must be on distinct cells; {list(dup)} is used twice")
        state.predators[:] = p
        state.prey[:] = q
        state.grid[:, p[:, 0], p[:, 1]] = PREDATOR
        if m:
            state.grid[:, q[:, 0], q[:, 1]] = PREY
        K.begin_episodes(WORLD.view(state), self.rules)
        return self._own(state)

    def _own(self, state: WorldState) -> WorldState:
        state._owner = self._token
        return state

    def _check(self, state: WorldState) -> None:
        """Validate a state before a kernel reads it: shapes, dtypes, cells in range always;
        the grid's consistency with the positions only for a state this core did not make
        (its own states stay consistent under its kernels)."""
        V.check_state(state, self.config, consistent=getattr(state, "_owner", None) is self._token)

    def reset_done(self, state: WorldState, done: np.ndarray, validate: bool = True) -> None:
        """Re-place, in place, the worlds where ``done`` is True (auto-reset).

        Each world continues its own generator, so this is deterministic.
        ``validate=False`` skips the checks of ``state`` (as :meth:`observe`;
        ``done`` is always checked).
        """
        if validate and getattr(state, "_owner", None) is self._token:
            # Re-placing rewrites the done worlds' cells and reads no others: shapes suffice.
            V.check_fields(state, self.config)
        elif validate:
            self._check(state)
        done = np.asarray(done)
        if done.shape != (state.n_worlds,) or done.dtype.kind not in "biu":
            raise ValueError(f"done must be a ({state.n_worlds},) boolean array, got {done.dtype} "
                             f"{done.shape}")
        K.start_worlds(done.astype(np.bool_), WORLD.view(state), self.rules)

    # -- observe ---------------------------------------------------------------
    def observe(self, state: WorldState, out: np.ndarray | None = None, validate: bool = True
                ) -> np.ndarray:
        """Every predator's observation: (B, N, obs_dim) float32 of 0/1.

        ``validate=False`` skips the checks of ``state`` and ``out`` (only for a
        state and buffer the caller made with this core and never edited, as
        the envs do in their loops: a bad array then reaches the kernel unchecked).
        """
        cfg = self.config
        shape = (state.n_worlds, cfg.n_predators, cfg.obs_dim)
        if validate:
            self._check(state)
        if out is None:
            out = np.empty(shape, np.float32)
        elif validate:
            V.check_out(out, shape)
        kernel = K.observe_batch if state.n_worlds >= self.parallel_min_worlds else K.observe_batch_serial
        kernel(WORLD.view(state), self.rules, out)
        return out

    # -- step ------------------------------------------------------------------
    def check_actions(self, actions: Any, n_worlds: int) -> np.ndarray:
        """Validate a (B, N) action array of integers 0..4."""
        a = np.asarray(actions)
        want = (n_worlds, self.config.n_predators)
        if a.shape != want:
            raise ValueError(f"actions must have shape {want} (worlds, predators), got {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            if not (np.issubdtype(a.dtype, np.floating) and np.all(a == np.round(a))):
                raise ValueError(f"actions must be integers in 0..4, got dtype {a.dtype}")
        if a.size and (a.min() < 0 or a.max() > 4):
            raise ValueError("actions must be integers in 0..4 (0 EAT, 1 left, 2 right, 3 up, 4 down)")
        return a.astype(np.int64, copy=False)

    def step(
        self, state: WorldState, actions: Any, inplace: bool = False, validate: bool = True
    ) -> tuple[WorldState, StepOutput]:
        """Advance every world one step.

        Args:
            state: the current state (left untouched unless ``inplace``).
            actions: (B, N) integers 0..4.
            inplace: update ``state`` itself (fast path for training loops).
            validate: check the actions and the state (skip only on trusted,
                already-checked input: a bad array reaches the compiled kernel unchecked).
        Returns:
            the new state and a :class:`StepOutput`.
        """
        cfg = self.config
        if validate:
            self._check(state)
        a = self.check_actions(actions, state.n_worlds) if validate else actions
        s = state if inplace else state.copy()
        # Every entry is written by the kernel (float32 directly: no cast copy).
        rewards = np.empty((s.n_worlds, cfg.n_predators), np.float32)
        adjacent = np.empty((s.n_worlds, cfg.n_predators), np.bool_)
        kernel = K.step_batch if s.n_worlds >= self.parallel_min_worlds else K.step_batch_serial
        n_enc = kernel(a, WORLD.view(s), self.rules, rewards, adjacent)
        self._own(s)
        terminated = (n_enc > 0) if cfg.end_on_capture else np.zeros(s.n_worlds, np.bool_)
        truncated = (s.t >= cfg.max_cycles) & ~terminated
        return s, StepOutput(
            rewards=rewards,
            adjacent=adjacent,
            encircled=s.encircled.copy(),
            terminated=terminated,
            truncated=truncated,
        )

    def metrics(self, state: WorldState) -> dict[str, np.ndarray]:
        """Per-world episode metrics so far (``docs/rules.md``, Capture and rewards)."""
        return {
            "team_reward": state.team_reward.copy(),
            "captured_steps": state.captured_steps.copy(),
            "capture_events": state.capture_events.copy(),
            "first_capture_step": state.first_capture.copy(),
        }
