"""PPO training throughput: the native VecEnv vs the SuperSuit route, side by side.

Both routes train the same SB3 PPO (same hyper-parameters, same number of
slots = worlds x predators) for the same number of agent-steps; the table gives
agent-steps per second of ``model.learn`` (rollouts + updates) and, for
context, of bare env stepping with random actions. Threads as in training:
one torch thread, numba held to one thread (see ``baselines.sb3_agents``).

    python benchmarks/bench_rl.py                      # default: 128,000 agent-steps each
    python benchmarks/bench_rl.py --timesteps 25600 --json out.json

This is a benchmark, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


def ppo_throughput(route: str, n_worlds: int, timesteps: int, seed: int = 0,
                   n_epochs: int | None = None) -> dict:
    from stable_baselines3 import PPO

    from baselines.sb3_agents import DEFAULTS, _model_kwargs
    from baselines.vec_env import make_vec_env

    hp = {**DEFAULTS["ppo"], "n_worlds": n_worlds}
    if n_epochs is not None:
        hp["n_epochs"] = n_epochs
    env = make_vec_env(route, n_worlds, seed=seed)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **_model_kwargs("ppo", hp))
    model.learn(hp["n_steps"] * env.num_envs)  # warm-up: one rollout + update
    t0 = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=True)
    wall = time.perf_counter() - t0
    return {"route": route, "agent_steps": int(model.num_timesteps), "wall_seconds": wall,
            "agent_steps_per_s": model.num_timesteps / wall}


def env_throughput(route: str, n_worlds: int, steps: int) -> float:
    from baselines.vec_env import make_vec_env, throughput

    env = make_vec_env(route, n_worlds, seed=0)
    throughput(env, 5)  # warm-up
    return throughput(env, steps)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=128_000, help="agent-steps per route")
    parser.add_argument("--n-worlds", type=int, default=32,
                        help="worlds (x20 predators = slots; the PPO default is 32)")
    parser.add_argument("--n-epochs", type=int, default=None,
                        help="PPO epochs per rollout (default: the baseline's, 1)")
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args(argv)

    from baselines.sb3_agents import DEFAULTS, limit_threads

    limit_threads()
    res = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
           "n_worlds": args.n_worlds, "slots": args.n_worlds * 20, "timesteps": args.timesteps,
           "routes": {}}
    for route in ("native", "supersuit"):
        r = ppo_throughput(route, args.n_worlds, args.timesteps, n_epochs=args.n_epochs)
        r["env_agent_steps_per_s"] = env_throughput(route, args.n_worlds,
                                                     200 if route == "native" else 40)
        res["routes"][route] = r
    nat, ss = res["routes"]["native"], res["routes"]["supersuit"]
    res["speedup_ppo"] = nat["agent_steps_per_s"] / ss["agent_steps_per_s"]
    res["speedup_env"] = nat["env_agent_steps_per_s"] / ss["env_agent_steps_per_s"]
    epochs = args.n_epochs or DEFAULTS["ppo"]["n_epochs"]
    print(f"PPO training throughput, {args.timesteps:,} agent-steps per route, "
          f"{args.n_worlds} worlds x 20 predators = {args.n_worlds * 20} slots, {epochs} epoch(s) "
          f"per rollout ({res['machine']})")
    print()
    print("| route | PPO learn (agent-steps/s) | env only, random actions (agent-steps/s) |")
    print("|---|---|---|")
    for route in ("native", "supersuit"):
        r = res["routes"][route]
        print(f"| {route} | {r['agent_steps_per_s']:,.0f} | {r['env_agent_steps_per_s']:,.0f} |")
    print(f"| native / supersuit | {res['speedup_ppo']:.1f}x | {res['speedup_env']:.1f}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2, default=lambda o: float(o) if isinstance(o, np.floating) else o)
    return res


if __name__ == "__main__":
    main()
