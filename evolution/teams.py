"""Evolved teams as policies, saved and loaded, plus ``load_team`` for any team spec.

An evolved team is one genome per robot slot: one genome (class evaluation:
every robot runs it) or N genomes (team evaluation: robot ``i`` runs genome
``i``). :class:`EvolvedTeam` is a team policy in the sense of
``pursuit_env.evaluate`` (``policy(obs, state) -> actions``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit, prange

from evolution import _kernels as K
from evolution.network import NetworkSpec, decode
from pursuit_env import _kernels as PK
from pursuit_env.atomic import atomic_savez
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.evaluate import TeamPolicy, random_policy

TEAM_FILE = "team.npz"


@njit(cache=True, parallel=True)
def _act(obs, robot_net, soff, dst, w, act, random_ties, rng, n_bits, out):
    for b in prange(obs.shape[0]):
        vals = np.zeros(K.N_NODES, np.float64)
        memo = K.new_tanh_memo()
        for i in range(obs.shape[1]):
            code = 0
            for k in range(n_bits):
                if obs[b, i, k] > 0.5:
                    code |= 1 << k
            K.forward(code, robot_net[i], soff, dst, w, act, vals, memo)
            out[b, i] = K.choose_action(vals, random_ties, rng, b)


class EvolvedTeam:
    """A team policy from evolved genomes.

    Args:
        genomes: (1, L) or (N, L) genomes.
        spec: their :class:`NetworkSpec`.
        env: the game they play (its observation layout).
        seed: seeds the tie-breaking generator (``ties="random"``).
    """

    def __init__(self, genomes: np.ndarray, spec: NetworkSpec, env: PursuitConfig,
                 seed: int = 0) -> None:
        genomes = np.atleast_2d(np.asarray(genomes, np.uint8))
        if genomes.shape[0] not in (1, env.n_predators):
            raise ValueError(f"a team has 1 or {env.n_predators} genomes, got {genomes.shape[0]}")
        self.genomes, self.spec, self.env = genomes, spec, env
        # Decode without folding: the policy reads the first 16 bits only and the
        # copy's edges are folded onto them below, exact for paper32.
        self.nets = decode(genomes, spec, fold_copy=env.observation == "paper32", prune=True)
        self.robot_net = (np.zeros(env.n_predators, np.int64) if genomes.shape[0] == 1
                          else np.arange(env.n_predators, dtype=np.int64))
        self.seed = seed
        self._rng: np.ndarray | None = None

    def __call__(self, obs: np.ndarray, state: WorldState | None = None) -> np.ndarray:
        """Actions (B, N) for observations (B, N, D)."""
        from evolution.network import ACTIVATIONS

        b = obs.shape[0]
        if self._rng is None or len(self._rng) != b:
            self._rng = PK.seed_worlds(self.seed, b, 0)
        out = np.empty(obs.shape[:2], np.int64)
        _act(np.ascontiguousarray(obs, np.float32), self.robot_net, self.nets.soff,
             self.nets.dst, self.nets.w, ACTIVATIONS[self.spec.activation],
             self.spec.ties == "random", self._rng, self.env.n_sensor_bits, out)
        return out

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
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"{path} is not a valid team file: {exc}") from None
        return cls(genomes, spec, env, seed)


def load_team(spec: str, config: PursuitConfig | None = None, seed: int = 0
              ) -> tuple[TeamPolicy, PursuitConfig]:
    """Resolve a team spec to ``(policy, game)``.

    ``spec`` is ``random``, a scripted team name (``baselines.scripted``), a
    Stable-Baselines3 model (``.zip``), an RLlib PPO folder
    (``baselines.rllib_agents``), or an evolved team (a run folder or a
    ``team.npz``). ``config`` defaults to the evolved team's own game, else the
    default game.
    """
    from baselines import scripted

    cfg = config or PursuitConfig()
    if spec == "random":
        return random_policy(seed), cfg
    if spec in scripted.SCRIPTED_TEAMS:
        return scripted.make_team(spec, cfg, seed), cfg
    path = Path(spec)
    from baselines import rllib_agents  # an RLlib PPO folder: its own game unless one is given

    if rllib_agents.is_rllib_model(path):
        game = config or rllib_agents.config_of(path)
        return rllib_agents.load_policy(path, game), game
    if path.suffix == ".zip" or (path.is_dir() and (path / "model.json").exists()):
        from baselines import sb3_agents  # an SB3 model, or its training folder

        return sb3_agents.load_policy(str(path), cfg), cfg
    if path.is_dir() or path.suffix == ".npz":
        team = EvolvedTeam.load(path, seed)
        return team, (config or team.env)
    names = ", ".join(dict.fromkeys(("random", *scripted.SCRIPTED_TEAMS)))
    raise ValueError(f"unknown team {spec!r}: give one of {names}, an SB3 .zip model, "
                     f"or an evolved run folder / team.npz")
