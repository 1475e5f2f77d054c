"""Evolved teams as policies, saved and loaded.

An evolved team is one genome per robot slot: one genome (class evaluation:
every robot runs it) or N genomes (team evaluation: robot ``i`` runs genome
``i``). :class:`EvolvedTeam` is a team policy in the sense of
``pursuit_env.evaluate`` (``policy(obs, state) -> actions``).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit, prange

from evolution import decision as K
from evolution import layout as L
from evolution.network import NetworkSpec, brain, decode
from pursuit_common.atomic import atomic_savez
from pursuit_env import kernels as PK
from pursuit_env import rng as R
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.rng import GOLDEN, M2, mix_array

TEAM_FILE = "team.npz"


def check_team_fits(genomes: np.ndarray, trained_on: PursuitConfig, game: PursuitConfig) -> None:
    """Raise ValueError unless a team evolved on ``trained_on`` can play ``game``.

    The network's inputs are the sensor bits, so the game must keep the team's
    ``sensor_range`` and ``observation``; a team of one genome per robot needs
    exactly that many robots (a one-genome team drives any number).
    """
    for name in ("sensor_range", "observation"):
        mine, theirs = getattr(trained_on, name), getattr(game, name)
        if mine != theirs:
            raise ValueError(f"{name} {theirs!r} does not fit this team: its networks read the "
                             f"inputs of {name} {mine!r}")
    n = genomes.shape[0]
    if n != 1 and n != game.n_predators:
        raise ValueError(f"n_predators {game.n_predators} does not fit this team: it holds one "
                         f"genome for each of {n} robots")


@njit(cache=True, parallel=True)
def _act(obs, robot_net, nets, brain, rng, where, out):
    for b in prange(obs.shape[0]):
        vals = np.zeros(L.N_NODES, np.float64)
        memo = K.new_tanh_memo()
        for i in range(obs.shape[1]):
            code = PK.code_of_obs(obs, b, i, where)
            out[b, i] = K.decide(code, robot_net[i], nets, brain, vals, memo, rng, b)


class EvolvedTeam:
    """A team policy from evolved genomes.

    Args:
        genomes: (1, L) or (N, L) genomes.
        spec: their :class:`NetworkSpec`.
        env: the game they play (its observation layout).
        seed: seeds the tie-breaking draws (``ties="random"``).

    Randomness. With a ``state``, the tie draws of world ``b`` come from a
    generator keyed by a hash of the team's seed, the world's generator state
    (``state.rng[b]``, unique to the world's episode) and its step
    ``state.t[b]``, like the scripted and MARL teams' draws: they never advance
    the world's generator and never depend on the batch size or on earlier
    calls, so episode ``e`` of :func:`~pursuit_env.evaluate.run_episodes`
    plays the same whatever ``batch`` is. Without a state (a bare observation
    array) the team falls back to its own generator, seeded per call size.
    """

    def __init__(self, genomes: np.ndarray, spec: NetworkSpec, env: PursuitConfig,
                 seed: int = 0) -> None:
        raw = np.asarray(genomes)
        if raw.dtype.kind not in "biu" or raw.ndim not in (1, 2) or raw.size == 0 \
                or not np.all((raw == 0) | (raw == 1)):
            raise ValueError("genomes must be a non-empty (n, L) array of bits 0/1")
        if raw.shape[-1] != spec.genome_bits:
            raise ValueError(f"genomes must be {spec.genome_bits} bits long for "
                             f"{spec.n_descriptors} descriptors, got {raw.shape[-1]}")
        genomes = np.atleast_2d(raw.astype(np.uint8))
        if genomes.shape[0] not in (1, env.n_predators):
            raise ValueError(f"a team has 1 or {env.n_predators} genomes, got {genomes.shape[0]}")
        if env.obs_dim > L.N_INPUT:
            raise ValueError(f"the game gives {env.obs_dim} inputs, the networks take at most "
                             f"{L.N_INPUT} (sensor_range / observation)")
        self.genomes, self.spec, self.env = genomes, spec, env
        # The policy reads the sensor bits once (wherever the mode puts them); a mode that
        # repeats them has the copy's edges folded onto the original bits, which is exact.
        self.nets = decode(genomes, spec, fold_copy=env.observation_mode.duplicated, prune=True)
        self._where = np.ascontiguousarray(PK.sensor_index(env).reshape(-1))
        self.robot_net = (np.zeros(env.n_predators, np.int64) if genomes.shape[0] == 1
                          else np.arange(env.n_predators, dtype=np.int64))
        self.seed = seed
        self._rng: np.ndarray | None = None

    def __call__(self, obs: np.ndarray, state: WorldState | None = None) -> np.ndarray:
        """Actions (B, N) for observations (B, N, D)."""
        obs = np.asarray(obs)
        want = (self.env.n_predators, self.env.obs_dim)
        if obs.ndim != 3 or obs.shape[1:] != want:
            raise ValueError(f"obs must have shape (B, {want[0]}, {want[1]}) for this team, "
                             f"got {obs.shape}")
        b = obs.shape[0]
        if state is not None and len(state.rng) == b:
            rng = self.world_keys(state)
        else:
            if self._rng is None or len(self._rng) != b:
                self._rng = R.seed_worlds(self.seed, b, 0)
            rng = self._rng
        out = np.empty(obs.shape[:2], np.int64)
        _act(np.ascontiguousarray(obs, np.float32), self.robot_net, self.nets.kernel_view(),
             brain(self.spec), rng, self._where, out)
        return out

    def reseeded(self, seed: int) -> EvolvedTeam:
        """This team with its tie draws seeded by ``seed``; the decoded networks are shared."""
        twin = copy.copy(self)
        twin.seed, twin._rng = seed, None
        return twin

    def world_keys(self, state: WorldState) -> np.ndarray:
        """(B,) uint64 tie generators of this step: a hash of (seed, world generator, step).

        A fresh array each call: the draws advance it, never ``state.rng``.
        """
        with np.errstate(over="ignore"):
            key = mix_array(np.uint64(self.seed % 2**63) ^ mix_array(state.rng.astype(np.uint64)))
            t = np.asarray(state.t).astype(np.uint64)
            # A constant of its own (5) keeps these keys apart from the MARL team's (3).
            return mix_array(key ^ mix_array(t * GOLDEN + M2 + np.uint64(5)))

    def save(self, path: str | Path, **meta: Any) -> None:
        """Write the team (genomes, network spec, game) atomically to ``path``."""
        info = {"network": self.spec.to_dict(), "env": self.env.to_dict(), **meta}
        atomic_savez(path, genomes=self.genomes, meta=np.array(json.dumps(info)))

    @classmethod
    def load(cls, path: str | Path, seed: int = 0) -> EvolvedTeam:
        """Read a team written by :meth:`save` (or a run folder holding ``team.npz``)."""
        path = Path(path)
        if path.is_dir():
            path = path / TEAM_FILE
        if not path.exists():
            raise FileNotFoundError(f"no evolved team at {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                genomes, meta = z["genomes"], json.loads(str(z["meta"]))
            spec = NetworkSpec(**meta["network"])
            env = PursuitConfig.from_dict(meta["env"])
            team = cls(genomes, spec, env, seed)
        except Exception as exc:  # noqa: BLE001 - truncated, empty, foreign: all one error
            raise ValueError(f"{path} is not a valid team file: {exc or type(exc).__name__}"
                             ) from None
        return team
