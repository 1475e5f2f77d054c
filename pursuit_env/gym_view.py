"""A single-agent Gymnasium view of the game: one learning predator.

Registered as ``pursuit_env/Pursuit-v0``. The learner is predator ``learner``;
the other predators are driven by ``teammates``, a callable mapping the (N, D)
observation array of all predators (row ``i``: predator ``i``) to N integer
actions in 0..4, an (N,) array or list; the learner's entry is ignored (default:
uniform random, from the env's own ``np_random`` so that seeding makes episodes
reproducible). For example, teammates that always stay and try to catch::

    def teammates(obs):                 # obs: (N, D) float32
        return np.zeros(len(obs), int)  # actions: (N,)

A callable that returns anything else (a scalar, a wrong length, values
outside 0..4) raises a ``ValueError`` that says so at the first ``step``.

Make it with ``gymnasium.make("pursuit_env:pursuit_env/Pursuit-v0", ...)``: the
``pursuit_env:`` prefix makes Gymnasium import the package (which registers the
id) first, so the call works in any process, a fresh worker's included.

Infos, from ``reset`` on, at every step: the ParallelEnv's six keys
(:data:`~pursuit_env.parallel.INFO_KEYS`) for the learner: ``adjacent``,
``encircled``, ``team_reward``, ``captured_steps``, ``capture_events``,
``first_capture_step`` (-1 until a capture). Render modes: ``ansi``,
``rgb_array`` and ``human`` (a matplotlib window, drawn at every reset and step).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pursuit_env import render as _render
from pursuit_env.core import BatchedPursuit, world_info
from pursuit_env.parallel import adjacent_to_prey

TeammatePolicy = Callable[[np.ndarray], np.ndarray]


class PursuitGymEnv(gym.Env):
    """One predator learns; the others follow ``teammates`` (see module docstring).

    Args:
        teammates: callable ``obs (N, D) -> actions (N,)`` in 0..4 (see the module
            docstring); ``None`` = random.
        learner: index of the learning predator.
        render_mode: ``None``, ``"ansi"``, ``"rgb_array"`` or ``"human"``.
        **options: the game's options (:class:`~pursuit_env.PursuitConfig`).
    """

    metadata = {"render_modes": ["ansi", "rgb_array", "human"], "render_fps": 4}

    def __init__(self, teammates: TeammatePolicy | None = None, learner: int = 0,
                 render_mode: str | None = None, **options: Any) -> None:
        self.core = BatchedPursuit(**options)
        cfg = self.core.config
        if not isinstance(learner, int) or not 0 <= learner < cfg.n_predators:
            raise ValueError(f"learner must be an integer in 0..{cfg.n_predators - 1}, got {learner!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        if teammates is not None and not callable(teammates):
            raise ValueError(f"teammates must be None or a callable obs (N, D) -> actions (N,), "
                             f"got {type(teammates).__name__}")
        self.teammates = teammates
        self.learner = learner
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (cfg.obs_dim,), np.float32)
        self.action_space = spaces.Discrete(5)
        self.world = None
        self._obs = None
        self._window: Any = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickle / deep-copy without the render window (it is reopened on the next render)."""
        state = self.__dict__.copy()
        state["_window"] = None
        return state

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        """Start an episode; ``options`` may place agents as in the ParallelEnv."""
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"reset options must be a dict or None, got "
                            f"{type(options).__name__} {options!r:.40}")
        options = dict(options or {})
        world_seed = int(self.np_random.integers(0, 2**62))
        self.world = self.core.reset(seed=world_seed, predators=options.get("predators"),
                                     prey=options.get("prey"))
        self._obs = self.core.observe(self.world, validate=False)[0]
        info = self._info(bool(adjacent_to_prey(self.world)[self.learner]))
        if self.render_mode == "human":
            self.render()
        return self._obs[self.learner].copy(), info

    def _info(self, adjacent: bool) -> dict[str, Any]:
        """The learner's info: the ParallelEnv's keys (INFO_KEYS), same types."""
        return {"adjacent": adjacent, **world_info(self.world)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Act for the learner; teammates act from their own observations."""
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in 0..4, got {action!r}")
        n = self.core.config.n_predators
        if self.teammates is None:
            joint = self.np_random.integers(0, 5, size=n)
        else:
            joint = self._teammate_actions(n)
        joint[self.learner] = int(action)
        self.world, out = self.core.step(self.world, joint[None, :], inplace=True)
        self._obs = self.core.observe(self.world, validate=False)[0]
        info = self._info(bool(out.adjacent[0, self.learner]))
        if self.render_mode == "human":
            self.render()
        return (self._obs[self.learner].copy(), float(out.rewards[0, self.learner]),
                bool(out.terminated[0]), bool(out.truncated[0]), info)

    def _teammate_actions(self, n: int) -> np.ndarray:
        """The teammates' (N,) actions, checked against the callable's contract."""
        obs = self._obs
        raw = self.teammates(obs.copy())
        arr = np.asarray(raw)
        d = obs.shape[1]
        integral = arr.dtype.kind in "iub" or (
            arr.dtype.kind == "f" and bool(np.all(np.isfinite(arr) & (arr == np.round(arr)))))
        if arr.shape != (n,) or not integral:
            raise ValueError(f"teammates must map the ({n}, {d}) observations to {n} integer "
                             f"actions in 0..4, shape ({n},); it returned {_describe(raw)}")
        joint = arr.astype(np.int64)
        if joint.min() < 0 or joint.max() > 4:
            raise ValueError(f"teammates must return actions in 0..4; it returned values "
                             f"{joint.min()}..{joint.max()}")
        return joint

    def render(self) -> str | np.ndarray | None:
        """ansi text, an RGB array of the world, or (``human``) draw it in a window."""
        out, self._window = _render.render(self.render_mode, self.world, self._window,
                                           self.metadata["render_fps"])
        return out

    def close(self) -> None:
        """Close the render window, if any."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None


def _describe(value: Any) -> str:
    """A short description of what a teammates callable returned."""
    arr = np.asarray(value) if not isinstance(value, dict) else None
    if arr is None:
        return "a dict"
    if arr.ndim == 0:
        return f"the scalar {value!r}"
    return f"shape {arr.shape}, dtype {arr.dtype}"
