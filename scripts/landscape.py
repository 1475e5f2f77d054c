"""The fitness landscape between 'riding' and 'encircling', on hand-built networks.

Each policy is a handful of direct input -> output descriptors (random ties,
so a robot that sees nothing wanders). Prints f1, f2, capture rate and mean
captured steps over 4,000 episodes, for the paper's prey and for a prey that
breaks ties at random.

    python scripts/landscape.py
"""

from __future__ import annotations

import numpy as np

from evolution.evaluate import play
from evolution.network import NetworkSpec, decode, encode_genome
from pursuit_env import rng as PK
from pursuit_env.config import PursuitConfig

# Sensor bits: predator L1 L2 R1 R2 U1 U2 D1 D2 = 0..7, prey the same = 8..15.
# Outputs: 53 EAT, 54 left, 55 right, 56 up, 57 down.
EAT = [(8, 53, 31), (10, 53, 31), (12, 53, 31), (14, 53, 31)]      # prey adjacent -> EAT
APPROACH = [(9, 54, 8), (11, 55, 8), (13, 56, 8), (15, 57, 8)]     # prey 2 away -> step to it
RIDE = [(12, 54, 8), (14, 54, 8), (9, 54, 8)]                      # prey above/below -> left
POLICIES = {
    "random walk (no edges)": [],
    "ride": RIDE,
    "EAT when adjacent": EAT,
    "approach": APPROACH,
    "EAT + 1 approach edge": EAT + APPROACH[:1],
    "EAT + 2 approach edges": EAT + APPROACH[:2],
    "approach + 1 EAT edge": APPROACH + EAT[:1],
    "EAT + approach (greedy)": EAT + APPROACH,
}


def main() -> None:
    """Print the table for both prey tie rules."""
    spec = NetworkSpec(n_descriptors=20, ties="random", activation="identity", mapping="ignore",
                       bias=False)
    episodes = 4000
    print("| prey policy | policy | f1 | f2 | team reward | capture rate | captured steps |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for prey in ("paper", "random_ties"):
        for name, descriptors in POLICIES.items():
            nets = decode(encode_genome(descriptors, 20)[None], spec, fold_copy=True)
            parts = []
            for w_adj, w_eat in ((1.0, 0.0), (0.0, 1.0)):
                env = PursuitConfig(reward_adjacent=w_adj, reward_eat=w_eat, prey_policy=prey)
                parts.append(play(nets, np.zeros((episodes, 20), np.int64),
                                  PK.seed_worlds(7, episodes, 0), env, spec))
            f1, f2 = parts[0].team_reward.mean(), parts[1].team_reward.mean()
            cs = parts[0].captured_steps
            print(f"| {prey} | {name} | {f1:.2f} | {f2:.2f} | {f1 + f2:.2f} | "
                  f"{(cs > 0).mean():.0%} | {cs.mean():.2f} |")


if __name__ == "__main__":
    main()
