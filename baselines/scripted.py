"""Scripted predator teams: ``random``, ``greedy`` and ``distributed``.

Every team is a :data:`~pursuit_env.evaluate.TeamPolicy`, a callable
``policy(obs, state) -> actions`` over B worlds at once (numba kernels).

==============  =====================================================  =======================
team            rule                                                   what it reads
==============  =====================================================  =======================
``random``      uniform over the 5 actions                             nothing
``greedy``      EAT when a prey is adjacent; step toward the nearest   observations only
                prey in sight; otherwise a uniformly random move
``distributed`` the paper's section 2.2 / Fig. 1 protocol: farthest    global positions
                predator first, each claims the free capture position  (``state.predators``,
                closest to it; claimed predators walk there and EAT;   ``state.prey``,
                the others play ``greedy`` (see :func:`make_distributed`)  ``state.grid``)
==============  =====================================================  =======================

Randomness. The random choices of a team are a hash of the team's seed, the
world's generator state (``state.rng[b]``, which is unique to the world's
episode and advances each step), the step ``t`` and the predator index. They do
not advance the world's generator and do not depend on the batch size, so
episode ``e`` of :func:`~pursuit_env.evaluate.run_episodes` plays the same
whatever ``batch`` is. The generator state is read only as a random key, never
as information about the game. If ``state`` is ``None`` the team falls back to
its own numpy generator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from baselines._kernels import (  # noqa: F401 - the action codes are re-exported
    DOWN,
    EAT,
    LEFT,
    RIGHT,
    UP,
    Positions,
    Rule,
    _assign_kernel,
    _distributed_kernel,
    _greedy_kernel,
    _random_kernel,
    _world_keys,
)
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.evaluate import TeamPolicy
from pursuit_env.kernels import sensor_index

UNASSIGNED_RULES = ("greedy", "stay", "random")
ORDERS = ("farthest", "nearest")


def _keys(seed: int, state: WorldState | None, n_worlds: int, fallback: np.random.Generator
          ) -> tuple[np.ndarray, np.ndarray]:
    """Per-world random keys and clocks (see the module docstring)."""
    if state is None:
        keys = fallback.integers(0, 2**63, size=n_worlds, dtype=np.int64).astype(np.uint64)
        return keys, np.zeros(n_worlds, np.int64)
    keys = np.empty(n_worlds, np.uint64)
    _world_keys(np.uint64(seed % 2**63), state.rng, keys)
    return keys, state.t.astype(np.int64, copy=False)


# -- public API ------------------------------------------------------------------
def capture_assignment(state: WorldState, order: str = "farthest") -> tuple[np.ndarray, np.ndarray]:
    """The distributed team's capture-position assignment in every world.

    Returns ``(target, rank)``, both (B, N) int64: ``target[b, i]`` is
    ``4 * prey_index + direction`` (direction 0 left, 1 right, 2 up, 3 down of
    that prey) or -1 when predator ``i`` has no position; ``rank[b, i]`` the
    order in which it chose (0 = the farthest predator, first), -1 if none.
    """
    b, n = state.predators.shape[:2]
    h, w = state.grid.shape[1:]
    target = np.empty((b, n), np.int64)
    rank = np.empty((b, n), np.int64)
    _assign_kernel(Positions(state.predators, state.prey, h, w), target, rank,
                   _nearest_first(order))
    return target, rank


def _check_obs(obs: np.ndarray, config: PursuitConfig) -> np.ndarray:
    obs = np.asarray(obs)
    if obs.ndim != 3 or obs.shape[1:] != (config.n_predators, config.obs_dim):
        raise ValueError(
            f"obs must have shape (B, {config.n_predators}, {config.obs_dim}), got {obs.shape}"
        )
    return np.ascontiguousarray(obs, dtype=np.float32)


def make_random(config: PursuitConfig, seed: int = 0) -> TeamPolicy:
    """Uniformly random actions 0..4 for every predator."""
    fallback = np.random.default_rng(seed)

    def random_team(obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        obs = _check_obs(obs, config)
        keys, t = _keys(seed, state, obs.shape[0], fallback)
        out = np.empty(obs.shape[:2], np.int64)
        _random_kernel(keys, t, out)
        return out

    return random_team


def make_greedy(config: PursuitConfig, seed: int = 0) -> TeamPolicy:
    """EAT beside a prey, step toward the nearest prey in sight, else a random action.

    Reads the observation bits only. "Nearest" is the smallest distance k
    along a sensor line; ties go by direction order left, right, up, down.
    Exploring is a uniform draw over the four moves (never EAT); exploring
    with all five actions scored lower (41.5 vs 43.8 team reward, 1000 episodes).
    """
    fallback = np.random.default_rng(seed)
    prey_bit = np.ascontiguousarray(sensor_index(config)[1])

    def greedy_team(obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        obs = _check_obs(obs, config)
        keys, t = _keys(seed, state, obs.shape[0], fallback)
        out = np.empty(obs.shape[:2], np.int64)
        _greedy_kernel(obs, prey_bit, keys, t, out)
        return out

    return greedy_team


def _nearest_first(order: str) -> bool:
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    return order == "nearest"


def make_distributed(config: PursuitConfig, seed: int = 0, unassigned: str = "greedy",
                     order: str = "farthest") -> TeamPolicy:
    """The paper's distributed strategy (section 2.2, Fig. 1), with communication.

    Every step, for each prey (a predator belongs to its nearest prey):

    1. its predators are ranked by torus distance to the prey, farthest first
       (ties: lower predator index first);
    2. in that order, each of the first four claims ("announces") the capture
       position -- one of the prey's four neighbours -- closest to itself
       among those not yet claimed (ties: left, right, up, down);
    3. a predator with a position steps toward it along a shortest torus path
       (larger gap first; the other shortening move if that cell is occupied;
       waits if both are), and EATs once there.

    With more than four predators most have no position. ``unassigned`` says
    what they do: ``"greedy"`` (default; the greedy script, so a predator
    that is already beside the prey stays and EATs, helping the ring),
    ``"stay"`` (always EAT, i.e. stand still) or ``"random"``.
    ``order="nearest"`` reverses step 1 (an ablation, not the paper's rule).
    Reads the global positions (``state``); ``state`` is required.
    """
    nearest_first = _nearest_first(order)
    if unassigned not in UNASSIGNED_RULES:
        raise ValueError(f"unassigned must be one of {UNASSIGNED_RULES}, got {unassigned!r}")
    code = UNASSIGNED_RULES.index(unassigned)
    fallback = np.random.default_rng(seed)
    prey_bit = np.ascontiguousarray(sensor_index(config)[1])

    def distributed_team(obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        if state is None:
            raise ValueError("the distributed team needs the global positions: pass the WorldState")
        obs = _check_obs(obs, config)
        keys, t = _keys(seed, state, obs.shape[0], fallback)
        out = np.empty(obs.shape[:2], np.int64)
        h, w = state.grid.shape[1:]
        _distributed_kernel(obs, prey_bit, state.grid, Positions(state.predators, state.prey, h, w),
                            keys, t, Rule(code, nearest_first), out)
        return out

    return distributed_team


def _distributed_variant(config: PursuitConfig, seed: int, variant: str) -> TeamPolicy:
    """``distributed[:<opt>[:<opt>]]``: each ``<opt>`` an order or a rule for the unassigned."""
    kw: dict[str, str] = {}
    for opt in (variant.split(":") if variant else []):
        key = "order" if opt in ORDERS else "unassigned" if opt in UNASSIGNED_RULES else None
        if key is None or key in kw:
            raise ValueError(
                f"bad distributed variant {'distributed:' + variant!r}: options are an order "
                f"{ORDERS} and/or a rule for predators without a position {UNASSIGNED_RULES}, "
                "each at most once"
            )
        kw[key] = opt
    return make_distributed(config, seed, **kw)


def _no_variant(make: Callable[[PursuitConfig, int], TeamPolicy]
                ) -> Callable[[PursuitConfig, int, str], TeamPolicy]:
    def build(config: PursuitConfig, seed: int, variant: str) -> TeamPolicy:
        if variant:
            raise ValueError(f"scripted team {make.__name__[5:]!r} takes no variant, got {variant!r}")
        return make(config, seed)

    return build


@dataclass(frozen=True)
class ScriptedTeam:
    """One registered scripted team.

    Attributes:
        build: ``build(config, seed, variant) -> TeamPolicy``; ``variant`` is what follows
            ``name:`` in a team spec (``""`` for none).
        rule: one line on what it does (the docs' and ``--help``'s tables).
        teacher: a sensible team to imitate (``pursuit train --warm-start``).
    """

    build: Callable[[PursuitConfig, int, str], TeamPolicy]
    rule: str
    teacher: bool = True


#: The scripted teams, name -> :class:`ScriptedTeam`: the one list the team specs
#: (``pursuit.teams``), ``--warm-start`` and the tests read. A new team is one entry here
#: (and its factory).
SCRIPTED_TEAMS: dict[str, ScriptedTeam] = {
    "random": ScriptedTeam(_no_variant(make_random), "uniform over the 5 actions", teacher=False),
    "greedy": ScriptedTeam(_no_variant(make_greedy),
                           "EAT beside a prey, else toward the nearest prey in sight"),
    "distributed": ScriptedTeam(_distributed_variant,
                                "the paper's capture-position protocol (global positions)"),
}

#: The scripted teams worth imitating (``pursuit train --warm-start``).
TEACHERS: tuple[str, ...] = tuple(n for n, t in SCRIPTED_TEAMS.items() if t.teacher)


def make_team(name: str, config: PursuitConfig, seed: int = 0) -> TeamPolicy:
    """The scripted team ``name`` (a key of :data:`SCRIPTED_TEAMS`, optionally
    ``name:variant``) for ``config``.

    ``distributed`` takes variants ``distributed:<opt>[:<opt>]`` where each
    ``<opt>`` is an order (``farthest``, ``nearest``) or a rule for predators
    without a position (``greedy``, ``stay``, ``random``); see
    :func:`make_distributed`. Example: ``distributed:nearest``.
    """
    if not isinstance(config, PursuitConfig):
        raise ValueError(f"config must be a PursuitConfig, got {type(config).__name__}")
    head, _, variant = str(name).partition(":")
    if head not in SCRIPTED_TEAMS:
        raise ValueError(f"unknown scripted team {name!r}; allowed: {', '.join(SCRIPTED_TEAMS)}")
    return SCRIPTED_TEAMS[head].build(config, seed, variant)
