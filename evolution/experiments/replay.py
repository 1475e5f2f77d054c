"""Replay evolved teams step by step and keep the trajectories.

``evolution.evaluate.play`` runs whole episodes in one fused kernel and returns
only their metrics. The behaviour phase analysis needs every position at every
step, so this module drives :class:`pursuit_env.core.BatchedPursuit` itself,
with the same compiled decision (``evolution.decision.decide``) and the
same per-world random draws in the same order as ``play``. A replay is
therefore the very episode ``play`` scores for the same world generator:
same placement, same ties, same move orders, same reward.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from evolution import decision as K
from evolution import layout as L
from evolution.network import NetworkSpec, brain, decode
from pursuit_env import kernels as PK
from pursuit_env import rng as R
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit


@dataclass
class Trajectories:
    """B recorded episodes of T steps.

    Attributes:
        predators: (B, T + 1, N, 2) cells; index 0 is the placement.
        prey: (B, T + 1, M, 2) cells.
        encircled: (B, T + 1, M) bool, each prey's status after each step.
        actions: (B, T, N) chosen actions.
        team_reward: (B,) the episode's summed reward.
        shape: the grid ``(H, W)``.
    """

    predators: np.ndarray
    prey: np.ndarray
    encircled: np.ndarray
    actions: np.ndarray
    team_reward: np.ndarray
    shape: tuple[int, int]

    @property
    def n_episodes(self) -> int:
        """Number of episodes B."""
        return int(self.predators.shape[0])


@njit(cache=True)
def _team_actions(world, rules, net_of, nets, brain, frozen, actions):  # noqa: ANN001, ANN202
    n_worlds, n = net_of.shape
    vals = np.zeros(L.N_NODES, np.float64)
    memo = K.new_tanh_memo()
    for b in range(n_worlds):
        for i in range(n):
            if frozen[b, i]:
                actions[b, i] = 0
                continue
            code = PK.sense_code(world.grid, b, PK.cell_of(world.predators, b, i, rules.width), rules.ray)
            actions[b, i] = K.decide(code, net_of[b, i], nets, brain, vals, memo, world.rng, b)


def replay(teams: np.ndarray, net_of: np.ndarray, world_rng: np.ndarray, env: PursuitConfig,
           spec: NetworkSpec, frozen: np.ndarray | None = None) -> Trajectories:
    """Play and record one episode per world.

    Args:
        teams: (G, L) genomes.
        net_of: (B, N) which genome drives robot ``i`` of world ``b``.
        world_rng: (B,) world generator states (``pursuit_env.rng.seed_worlds``),
            exactly as for ``evolution.evaluate.play``.
        env, spec: the game and the network rules.
        frozen: (B, N) robots that always EAT.
    """
    net_of = np.ascontiguousarray(net_of, np.int64)
    b, n = net_of.shape
    if n != env.n_predators:
        raise ValueError(f"net_of has {n} robots per world, the game has {env.n_predators}")
    if frozen is None:
        frozen = np.zeros((b, n), np.bool_)
    nets = decode(np.asarray(teams, np.uint8), spec, env.observation_mode.duplicated, prune=True)
    core = BatchedPursuit(env)
    state = core.start(np.array(world_rng, np.uint64).copy())
    t_max, m = env.max_cycles, env.n_prey
    pred = np.empty((b, t_max + 1, n, 2), np.int64)
    prey = np.empty((b, t_max + 1, m, 2), np.int64)
    enc = np.empty((b, t_max + 1, m), np.bool_)
    acts = np.empty((b, t_max, n), np.int64)
    pred[:, 0], prey[:, 0], enc[:, 0] = state.predators, state.prey, state.encircled
    a = np.zeros((b, n), np.int64)
    for t in range(t_max):
        _team_actions(PK.view(state), core.rules, net_of, nets.kernel_view(), brain(spec),
                      frozen, a)
        acts[:, t] = a
        core.step(state, a, inplace=True, validate=False)
        pred[:, t + 1], prey[:, t + 1], enc[:, t + 1] = state.predators, state.prey, state.encircled
    return Trajectories(pred, prey, enc, acts, state.team_reward.copy(), env.shape)


def replay_teams(teams: np.ndarray, episodes: int, seed: int, env: PursuitConfig,
                 spec: NetworkSpec) -> Trajectories:
    """``episodes`` episodes of each team, teams given as (K, T, L) genomes.

    A team of one genome (class evaluation) drives all robots; a team of N
    genomes puts genome ``i`` on robot ``i``. Episode ``e`` of every team uses
    world ``e`` of ``seed``. Episodes are ordered team-major: (K * episodes).
    """
    teams = np.asarray(teams, np.uint8)
    k, size, bits = teams.shape
    n = env.n_predators
    if size not in (1, n):
        raise ValueError(f"a team holds 1 or {n} genomes, got {size}")
    flat = teams.reshape(k * size, bits)
    base = np.arange(k)[:, None, None] * size
    per_robot = np.zeros((1, 1, n), np.int64) if size == 1 else np.arange(n)[None, None, :]
    net_of = np.broadcast_to(base + per_robot, (k, episodes, n)).reshape(-1, n)
    rng = np.tile(R.seed_worlds(int(seed), episodes, 0), k)
    return replay(flat, net_of, rng, env, spec)
