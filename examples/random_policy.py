"""A random team in the PettingZoo ParallelEnv, drawn as text.

Every predator picks a random action each step; the ansi frames are printed as
the episode goes, then the episode's metrics (docs/rules.md, Capture and rewards).

    python examples/random_policy.py [--seed 0] [--steps 20] [--no-frames]
"""

from __future__ import annotations

import argparse

import pursuit_env


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description="random predators in the pursuit ParallelEnv")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=20, help="episode length (max_cycles)")
    ap.add_argument("--no-frames", action="store_true", help="print only the metrics")
    args = ap.parse_args(argv)

    env = pursuit_env.parallel_env(render_mode="ansi", max_cycles=args.steps)
    observations, infos = env.reset(seed=args.seed)
    # Seed the action spaces too, so the whole run repeats for a given --seed.
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(args.seed + i)
    if not args.no_frames:
        print(env.render())
    last_infos: dict = {}
    while env.agents:
        actions = {agent: int(env.action_space(agent).sample()) for agent in env.agents}
        observations, rewards, terminations, truncations, last_infos = env.step(actions)
        if not args.no_frames:
            print(env.render())
    env.close()

    # The last step's infos carry the episode metrics (the same for every agent).
    info = last_infos["predator_0"]
    metrics = {k: info[k] for k in ("team_reward", "captured_steps", "capture_events",
                                    "first_capture_step")}
    print("episode metrics:")
    for k, v in metrics.items():
        print(f"  {k}: {v}")
    return metrics


if __name__ == "__main__":
    main()
