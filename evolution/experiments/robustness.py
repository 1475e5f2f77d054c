"""Robustness to defective robots: an evolved team with k robots frozen in place.

The paper ends by claiming that cooperation lets "another [robot] replace"
one that "becomes defected". Here a *defective* robot is frozen: it always
chooses EAT (stays in place; it still blocks its cell and still earns f1/f2
like any robot, which is what a stuck robot on the grid would do). For each
k = 0..5 and each of many episodes, k robots are chosen uniformly at random
(from a generator separate from the world's, so episode e is the same world
for every k) and the team plays the episode through
``evolution.evaluate.play``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evolution.evaluate import play
from evolution.network import NetworkSpec, decode
from pursuit_env import rng as PK
from pursuit_env.config import PursuitConfig


@dataclass
class Robustness:
    """Per-episode results of ``measure`` for each k.

    Attributes:
        ks: (K,) numbers of frozen robots.
        captured: (K, E) the prey was encircled at some step.
        captured_steps: (K, E) steps with the prey encircled.
        team_reward: (K, E).
    """

    ks: np.ndarray
    captured: np.ndarray
    captured_steps: np.ndarray
    team_reward: np.ndarray


def frozen_masks(k: int, episodes: int, n: int, seed: int) -> np.ndarray:
    """(E, N) masks with exactly ``k`` frozen robots per episode, uniformly chosen."""
    if not 0 <= k <= n:
        raise ValueError(f"k must be in 0..{n}, got {k}")
    rng = np.random.default_rng([int(seed), int(k), 0x5EED])
    # the k robots with the smallest random keys: a uniform k-subset per episode
    chosen = np.argsort(rng.random((episodes, n)), axis=1)[:, :k]
    masks = np.zeros((episodes, n), np.bool_)
    np.put_along_axis(masks, chosen, True, axis=1)
    return masks


def measure(team: np.ndarray, env: PursuitConfig, spec: NetworkSpec,
            ks: tuple[int, ...] | list[int] = (0, 1, 2, 3, 4, 5), episodes: int = 200,
            seed: int = 0) -> Robustness:
    """Play ``team`` ((1, L): one genome drives all robots; or (N, L)) with k frozen.

    Episode ``e`` is world ``e`` of ``seed`` for every k.
    """
    team = np.asarray(team, np.uint8)
    n = env.n_predators
    if team.ndim != 2 or team.shape[0] not in (1, n):
        raise ValueError(f"a team is (1, L) or ({n}, L) genomes, got shape {team.shape}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    nets = decode(team, spec, env.observation_mode.duplicated, prune=True)
    per_robot = np.zeros(n, np.int64) if team.shape[0] == 1 else np.arange(n)
    net_of = np.broadcast_to(per_robot, (episodes, n)).copy()
    world = PK.seed_worlds(int(seed), episodes, 0)
    ks = np.array(list(ks), np.int64)
    cap = np.zeros((len(ks), episodes), np.bool_)
    steps = np.zeros((len(ks), episodes))
    rew = np.zeros((len(ks), episodes))
    for j, k in enumerate(ks):
        res = play(nets, net_of, world.copy(), env, spec, frozen_masks(int(k), episodes, n, seed))
        cap[j] = res.captured_steps > 0
        steps[j] = res.captured_steps
        rew[j] = res.team_reward
    return Robustness(ks, cap, steps, rew)


def scripted_team(spec: NetworkSpec) -> np.ndarray:
    """A hand-made team (1, L): EAT when the prey is adjacent, step toward it when
    it is seen two cells away, otherwise whatever the output ties give (random
    moves under ``ties="random"``). Written as direct input -> output
    descriptors, so it is a genome like any evolved one; it is the reference
    that shows what the robustness measurement sees on a team that captures.
    """
    from evolution.network import encode_genome

    # Under mapping="modulo" a to-field t names node 32 + t % 26.
    to = (lambda node: node - 32) if spec.mapping == "modulo" else (lambda node: node)
    desc = []
    for d in range(4):  # left, right, up, down: prey bits 8 + 2d (k=1), 9 + 2d (k=2)
        desc.append((8 + 2 * d, to(53), 31))          # adjacent prey -> EAT
        desc.append((8 + 2 * d + 1, to(54 + d), 15))  # prey two away -> step toward it
    return encode_genome(desc, spec.n_descriptors)[None]
