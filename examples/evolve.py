"""Evolve a team for a few hundred generations and plot its reward curve.

    python examples/evolve.py [--generations 400] [--out runs/example]
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from evolution.artifacts import moving_average  # noqa: E402
from evolution.run import evolve  # noqa: E402
from evolution.trainer import EvolveConfig  # noqa: E402


def main() -> None:
    """Run, print the held-out summary, save the curve."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/example")
    a = ap.parse_args()
    result = evolve(EvolveConfig(generations=a.generations, seed=a.seed), out=a.out)
    reward = result.metrics[:, 0]
    held = result.summary["held_out"]
    print(f"first 10% of generations: team reward {reward[: len(reward) // 10].mean():.1f}; "
          f"last 10%: {reward[-len(reward) // 10 :].mean():.1f}; held-out best team: "
          f"{held['team_reward']['mean']:.1f} (capture rate {held['captured']['mean']:.0%})")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(reward, alpha=0.3, label="team reward")
    ax.plot(moving_average(reward, 25), label="moving average (25)")
    ax.set_xlabel("generation")
    ax.set_ylabel("team reward")
    ax.legend()
    fig.tight_layout()
    fig.savefig(f"{a.out}/example_curve.png", dpi=100)
    print(f"wrote {a.out}/example_curve.png")


if __name__ == "__main__":
    main()
