"""Pinned fingerprints of whole trajectories: speed work must not change the game.

Each case plays a fixed set of episodes (the batched core under seeded random
actions with auto-reset, and the GA's fused episode kernel on seeded random
genomes, class and team evaluation) and hashes everything observable:
observations, positions, rewards and episode metrics. The expected digests were
recorded before the kernels were rewritten around flat cells and lookup tables
(and must stay the same through any later optimisation). A change here means
the rules, the random draw order or the network arithmetic changed: that is a
behaviour change, not a speed-up, and old results would no longer replay.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from evolution.evaluate import play
from evolution.network import NetworkSpec, decode, random_genomes
from pursuit_env import BatchedPursuit, PursuitConfig
from pursuit_env import rng as PK

CORE_CASES = {
    "paper": ({}, "f736a860736152b7"),
    "prey_random": ({"prey_policy": "random_ties"}, "fddad322179537cf"),
    "index_order": ({"move_order": "index"}, "5df00d68113d8257"),
    "odd": ({"grid_size": (7, 9), "n_predators": 12, "n_prey": 2, "max_cycles": 7,
             "observation": "sensors16", "prey_sensor_range": 1, "sensor_range": 3},
            "e708b0bbb05f3f48"),
    "crowded": ({"grid_size": 5, "n_predators": 18, "n_prey": 1, "max_cycles": 9},
                "558881f555a09edd"),
}

EVO_CASES = {
    "defaults": (NetworkSpec(), {}, "62afd25959fc0663", "7dcee1f9df907b1e"),
    "literal": (NetworkSpec(mapping="ignore", ties="lowest"), {},
                "e2079ffe4915ebdc", "e803e5c440977804"),
    "prey_random": (NetworkSpec(), {"prey_policy": "random_ties"},
                    "0c780877a4b7407e", "5d69c7630bfe8eb5"),
    "index_order_7x9": (NetworkSpec(), {"move_order": "index", "grid_size": (7, 9)},
                        "74bec4ad31805955", "c2570f1e95d95b44"),
}


def core_digest(options: dict) -> str:
    cfg = PursuitConfig(**options)
    core = BatchedPursuit(cfg)
    state = core.reset(seed=7, n_worlds=40)
    rng = np.random.default_rng(3)
    h = hashlib.sha256()
    for _ in range(3 * cfg.max_cycles):
        h.update(core.observe(state).tobytes())
        actions = rng.integers(0, 5, size=(40, cfg.n_predators))
        state, _ = core.step(state, actions)
        h.update(state.predators.tobytes())
        h.update(state.prey.tobytes())
        core.reset_done(state, state.t >= cfg.max_cycles)
    return h.hexdigest()[:16]


def evo_digest(spec: NetworkSpec, options: dict, team: bool) -> str:
    cfg = PursuitConfig(**options)
    w = 64
    genomes = random_genomes(spec, (w,), np.random.default_rng(11))
    nets = decode(genomes, spec, fold_copy=cfg.observation == "paper32")
    if team:
        net_of = np.arange(w * cfg.n_predators).reshape(w, cfg.n_predators) % w
    else:
        net_of = np.arange(w)[:, None].repeat(cfg.n_predators, axis=1)
    out = play(nets, net_of, PK.seed_worlds(5, w, 0), cfg, spec)
    h = hashlib.sha256()
    for x in (out.robot_reward, out.team_reward, out.captured_steps, out.capture_events,
              out.first_capture):
        h.update(np.ascontiguousarray(x).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", CORE_CASES)
def test_core_trajectories_are_pinned(name):
    options, digest = CORE_CASES[name]
    assert core_digest(options) == digest


@pytest.mark.parametrize("name", EVO_CASES)
def test_fused_episodes_are_pinned(name):
    spec, options, class_digest, team_digest = EVO_CASES[name]
    assert evo_digest(spec, options, team=False) == class_digest
    assert evo_digest(spec, options, team=True) == team_digest
