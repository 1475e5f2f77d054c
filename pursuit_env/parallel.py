"""The pursuit game as a PettingZoo ``ParallelEnv`` (a thin adapter over the core).

==================  ===========================================================
Agents              ``predator_0 .. predator_{N-1}`` (default N = 20)
Action space        ``Discrete(5)``: 0 EAT (stay), 1 left, 2 right, 3 up, 4 down
Observation space   ``Box(0, 1, (32,), float32)``; ``(16,)`` with ``sensors16``
State space         ``Box(0, 1, (H, W, 2), float32)``: predator, prey channels
Observation         for left, right, up, down and k = 1..r: predator at distance
                    k? (4r bits), then the same for prey (4r bits); ``paper32``
                    appends an exact copy of these 16 bits
Reward (per robot)  ``f1 * reward_adjacent + f2 * reward_eat``; f1: 4-adjacent
                    to a prey; f2: chose EAT, adjacent, and that prey encircled
Prey                flees: the free neighbour (or stay) maximising the summed
                    torus distance to predators it sees; ties left > right >
                    up > down > stay
Encircled           all four neighbours of the prey hold predators
Episode end         every agent truncated after ``max_cycles`` (20) steps;
                    terminated at a capture with ``end_on_capture=True``
Infos (per robot)   the same six keys from ``reset`` on, at every step:
                    ``adjacent`` (bool, this robot 4-adjacent to a prey),
                    ``encircled`` (bool, some prey encircled), and the
                    episode so far: ``team_reward`` (float), ``captured_steps``,
                    ``capture_events`` (int), ``first_capture_step`` (int, -1
                    until a capture)
Seeding             ``reset(seed=s)`` seeds the world and ``np_random`` (a
                    ``numpy.random.Generator``, for wrappers such as frame skip)
==================  ===========================================================

Grid: an ``H x W`` torus, ``(row, col)``, up = row - 1. Each step the predators
move one at a time (random order by default), a move into an occupied cell is
blocked; then the prey move; then rewards are computed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from pursuit_env import render as _render
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WORLD_INFO_KEYS, BatchedPursuit, WorldState, world_info
from pursuit_env.render import show_frame  # noqa: F401 - re-exported

#: The info keys of every agent, from ``reset`` on (see the module docstring).
INFO_KEYS = ("adjacent", *WORLD_INFO_KEYS)
# numpy's integer scalars that the fast path of step() takes (converted to int).
_NP_INTS = frozenset({np.int64, np.int32, np.int16, np.int8, np.uint8, np.uint16, np.uint32,
                      np.uint64, np.intp})

metadata = {
    "name": "pursuit_v0",
    "render_modes": ["ansi", "rgb_array", "human"],
    "render_fps": 4,
    "is_parallelizable": True,
}


class PursuitParallelEnv(ParallelEnv):
    """PettingZoo ParallelEnv of the paper's pursuit game; one world of the core.

    Args:
        render_mode: ``None``, ``"ansi"``, ``"rgb_array"`` or ``"human"``.
        config: a :class:`PursuitConfig`, or give its fields as keywords.
    """

    metadata = metadata

    def __init__(self, render_mode: str | None = None, config: PursuitConfig | None = None,
                 **options: Any) -> None:
        if render_mode is not None and render_mode not in metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {metadata['render_modes']}, got {render_mode!r}"
            )
        self.core = BatchedPursuit(config, **options)
        self.config = self.core.config
        self.render_mode = render_mode
        n = self.config.n_predators
        self.possible_agents = [f"predator_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space = spaces.Box(0.0, 1.0, (self.config.obs_dim,), np.float32)
        self._act_space = spaces.Discrete(5)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        h, w = self.config.shape
        self.state_space = spaces.Box(0.0, 1.0, (h, w, 2), np.float32)
        self.world: WorldState | None = None
        self._next_seed: int | None = None
        self._window: Any = None
        self._np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator, seeded by ``reset(seed=...)`` (as Gymnasium's ``Env.np_random``).

        Wrappers draw from it (PettingZoo's and SuperSuit's frame skip with a
        random range); the game itself draws from the world's own generator.
        Read before any seeded reset, it is seeded from the OS.
        """
        if self._np_random is None:
            self._np_random, self.np_random_seed = seeding.np_random()
        return self._np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random = value
        self.np_random_seed = -1

    def __getstate__(self) -> dict[str, Any]:
        """Pickle / deep-copy without the render window (it is reopened on the next render)."""
        state = self.__dict__.copy()
        state["_window"] = None
        return state

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same for all)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent`` (the same for all)."""
        return self._act_space

    # -- PettingZoo API --------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode.

        ``options={"predators": [[r, c], ...], "prey": [[r, c], ...]}`` places
        the agents exactly. Without a seed, the previous world's generator
        continues, as Gymnasium's ``np_random`` does.
        """
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"reset options must be a dict or None, got "
                            f"{type(options).__name__} {options!r:.40}")
        options = dict(options or {})
        unknown = sorted(set(options) - {"predators", "prey"})
        if unknown:
            # PettingZoo's own API test passes foreign options, so warn, don't fail.
            import gymnasium

            gymnasium.logger.warn(f"ignoring unknown reset option(s) {unknown}; "
                                  "known: ['predators', 'prey']")
        if seed is None and self.world is not None:
            rng = self.world.rng.copy()
            self.world = self.core.start(rng, options.get("predators"), options.get("prey"))
        else:
            self.world = self.core.reset(seed=seed, n_worlds=1, predators=options.get("predators"),
                                         prey=options.get("prey"))
        if seed is not None:  # validated by the core's reset above
            self._np_random, self.np_random_seed = seeding.np_random(int(seed))
        self.agents = list(self.possible_agents)
        obs = self._observations()
        infos = self._infos(self.agents, self._adjacent_now(), bool(self.world.encircled[0].any()))
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Apply one joint action ``{agent: int in 0..4}`` for every live agent."""
        if self.world is None or not self.agents:
            raise RuntimeError("step() called before reset() or after the episode ended")
        joint = self._joint_fast(actions)
        if joint is None:
            joint = self._joint_checked(actions)
        self.world, out = self.core.step(self.world, joint, inplace=True, validate=False)
        obs = self._observations()
        term = bool(out.terminated[0])
        trunc = bool(out.truncated[0])
        any_enc = bool(out.encircled[0].any())
        final = term or trunc
        agents = self.agents
        rew = out.rewards[0].tolist()
        adj = out.adjacent[0].tolist()
        if len(agents) != len(self.possible_agents):  # pragma: no cover - all agents live together
            rew = [rew[self._index[a]] for a in agents]
            adj = [adj[self._index[a]] for a in agents]
        rewards = dict(zip(agents, rew))
        terminations = dict.fromkeys(agents, term)
        truncations = dict.fromkeys(agents, trunc)
        infos = self._infos(agents, adj, any_enc)
        if final:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _infos(self, agents: list[str], adjacent: list[bool], encircled: bool) -> dict[str, dict]:
        """Every agent's info dict: its ``adjacent`` flag, then the world's keys (INFO_KEYS)."""
        world = world_info(self.world, encircled=encircled)
        return {a: {"adjacent": x, **world} for a, x in zip(agents, adjacent)}

    def _adjacent_now(self) -> list[bool]:
        """Per live agent: 4-adjacent to a prey in the current world (the f1 test)."""
        adj = adjacent_to_prey(self.world).tolist()
        return [adj[self._index[a]] for a in self.agents]

    def _joint_fast(self, actions: Any) -> np.ndarray | None:
        """The (1, N) action array when every live agent has an int (Python's or a
        numpy integer scalar) in 0..4 and nothing else is given; ``None`` sends the
        input to the full check."""
        if type(actions) is not dict or len(actions) != len(self.agents) or (
                len(self.agents) != len(self.possible_agents)):
            return None
        joint = [0] * len(self.possible_agents)
        index = self._index
        for agent, a in actions.items():
            i = index.get(agent)
            t = type(a)
            if t is not int:
                if t not in _NP_INTS:
                    return None
                a = int(a)  # numpy scalars compare and convert slower than ints
            if i is None or not 0 <= a <= 4:
                return None
            joint[i] = a
        return np.array([joint], np.int64)

    def _joint_checked(self, actions: Any) -> np.ndarray:
        """Validate ``actions`` agent by agent, raising a ValueError that names the
        agent and what is allowed; return the (1, N) action array."""
        joint = np.zeros((1, len(self.possible_agents)), np.int64)
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        for agent in actions:
            if agent not in self._index:
                raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents[0]}.."
                                 f"{self.possible_agents[-1]}")
        for agent in self.agents:
            if agent not in actions:
                raise ValueError(f"missing action for agent {agent!r}; every live agent must act")
            a = actions[agent]
            if isinstance(a, np.ndarray) and a.shape == ():
                a = a.item()
            if isinstance(a, bool) or not isinstance(a, int | np.integer) or not 0 <= a <= 4:
                raise ValueError(
                    f"action for {agent} must be an integer in 0..4 "
                    f"(0 EAT, 1 left, 2 right, 3 up, 4 down), got {a!r}"
                )
            joint[0, self._index[agent]] = int(a)
        return joint

    def _observations(self) -> dict[str, np.ndarray]:
        o = self.core.observe(self.world, validate=False)[0]  # the env's own world
        if len(self.agents) == len(self.possible_agents):
            return dict(zip(self.agents, o))
        return {a: o[self._index[a]] for a in self.agents}  # pragma: no cover

    def state(self) -> np.ndarray:
        """Global grid (H, W, 2) float32: channel 0 predators, channel 1 prey."""
        if self.world is None:
            raise RuntimeError("state() called before reset()")
        g = self.world.grid[0]
        return np.stack([(g == 1), (g == 2)], axis=-1).astype(np.float32)

    def episode_metrics(self) -> dict[str, Any]:
        """The episode's metrics so far: team reward, captured steps, events, first capture."""
        m = self.core.metrics(self.world)
        return {k: (float(v[0]) if k == "team_reward" else int(v[0])) for k, v in m.items()}

    @property
    def predator_positions(self) -> dict[str, tuple[int, int]]:
        """Current cell ``(row, col)`` of every predator."""
        p = self.world.predators[0]
        return {a: (int(p[i, 0]), int(p[i, 1])) for i, a in enumerate(self.possible_agents)}

    @property
    def prey_positions(self) -> list[tuple[int, int]]:
        """Current cell ``(row, col)`` of every prey."""
        return [(int(r), int(c)) for r, c in self.world.prey[0]]

    def render(self) -> str | np.ndarray | None:
        """Draw the world per ``render_mode`` (ansi text, RGB array, or a window)."""
        out, self._window = _render.render(self.render_mode, self.world, self._window,
                                           metadata["render_fps"])
        return out

    def close(self) -> None:
        """Close the render window, if any."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None


def adjacent_to_prey(world: WorldState) -> np.ndarray:
    """(N,) bool: each predator of world 0 has a prey on one of its four torus neighbours."""
    prey = world.grid[0] == 2  # grid codes: 0 empty, 1 predator, 2 prey
    near = np.roll(prey, 1, 0) | np.roll(prey, -1, 0) | np.roll(prey, 1, 1) | np.roll(prey, -1, 1)
    p = world.predators[0]
    return near[p[:, 0], p[:, 1]]
