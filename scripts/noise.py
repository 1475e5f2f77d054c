"""Why single-episode evaluation loses the encircler: the per-episode reward of a
greedy encircler against an evolved rider, on the same episodes.

The greedy policy is written as a network of the default kind (the 8 edges of
``scripts/landscape.py`` plus bias -> EAT with weight -1, so a blind robot
picks one of the four moves); the rider is the best genome of the shipped
20,000-generation default populations (``benchmarks/data``). Both play the
same 4,000 episodes of the paper's game. Prints each one's mean, median and
standard deviation, and how often the greedy team's mean over n shared
episodes beats the rider's (n = 1, 10, 20): what a tournament on n episodes
sees.

    python scripts/noise.py [--out docs/study/noise.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from evolution.evaluate import play
from evolution.network import NetworkSpec, decode, encode_genome
from pursuit_env import rng as PK
from pursuit_env.config import PursuitConfig

# (source, target, weight) in the default "modulo" mapping: a target field t
# means node 32 + t % 26 (outputs EAT..down = 53..57 are t = 21..25) and source
# 53 is the bias node.
EAT = [(8, 21, 31), (10, 21, 31), (12, 21, 31), (14, 21, 31)]      # prey adjacent -> EAT
APPROACH = [(9, 22, 8), (11, 23, 8), (13, 24, 8), (15, 25, 8)]     # prey 2 away -> step to it
BIAS_EAT = [(53, 21, -1)]                                          # blind: one of the moves
DATA = Path(__file__).resolve().parent.parent / "benchmarks" / "data" / "evolved_default_20k.npz"


def rewards(genome: np.ndarray, spec: NetworkSpec, env: PursuitConfig, episodes: int, seed: int
            ) -> np.ndarray:
    """Team reward of a class team of ``genome`` on episodes ``0..episodes-1`` of ``seed``."""
    nets = decode(genome[None], spec, fold_copy=True, prune=True)
    res = play(nets, np.zeros((episodes, env.n_predators), np.int64),
               PK.seed_worlds(seed, episodes, 0), env, spec)
    return res.team_reward, res.captured_steps


def main() -> None:
    """Print (and optionally write) the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=4000)
    p.add_argument("--out", type=Path)
    a = p.parse_args()
    spec, env = NetworkSpec(), PursuitConfig()
    greedy = encode_genome(EAT + APPROACH + BIAS_EAT, spec.n_descriptors)
    z = np.load(DATA)
    pop = np.unpackbits(z["bits"], axis=1, count=int(z["n_bits"]))
    pick = [rewards(g, spec, env, 200, 1)[0].mean() for g in pop]
    rider = pop[int(np.argmax(pick))]
    g, gc = rewards(greedy, spec, env, a.episodes, 7)
    r, rc = rewards(rider, spec, env, a.episodes, 7)
    lines = ["| team | mean | median | sd | capture rate |", "|---|---:|---:|---:|---:|"]
    for name, x, c in (("greedy as a network", g, gc), ("evolved rider", r, rc)):
        lines.append(f"| {name} | {x.mean():.1f} | {np.median(x):.0f} | {x.std():.0f} | "
                     f"{(c > 0).mean():.0%} |")
    lines += ["", "| episodes per evaluation | greedy's mean beats the rider's |", "|---:|---:|"]
    for n in (1, 10, 20):
        m = a.episodes // n
        gm, rm = g[: m * n].reshape(m, n).mean(1), r[: m * n].reshape(m, n).mean(1)
        lines.append(f"| {n} | {(gm > rm).mean():.0%} |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
