"""Train the shared PPO policy with RLlib on several env runners, then score it.

Needs ``pip install -e ".[rl,integrations]"`` (ray[rllib]). On one machine this
starts a local Ray; ``--ray-address auto`` joins a running cluster instead
(install this package on every node). The saved folder is a team for
``pursuit eval`` and ``pursuit compare``:

    python examples/rllib_ppo.py --timesteps 2000000 --env-runners 2 --out runs/rllib_ppo
    pursuit eval runs/rllib_ppo --episodes 1000 --trust-model
    pursuit compare --teams "greedy,RLlib PPO=runs/rllib_ppo" --trust-model --out runs/compare_rllib
"""

from __future__ import annotations

import argparse
import json

from baselines import rllib_agents
from pursuit_env import PursuitConfig


def main(argv: list[str] | None = None) -> int:
    """Parse the flags, train, print the sidecar's cost fields."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, required=True, help="agent-steps to train (at least)")
    p.add_argument("--env-runners", type=int, default=2, help="Ray sampling actors (default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="output folder (checkpoint/ and rllib.json)")
    p.add_argument("--ray-address", default=None, help="join this Ray cluster (e.g. auto)")
    p.add_argument("--config", default=None, help="JSON file of game options (PursuitConfig fields)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help=f"override a hyper-parameter, one of {sorted(rllib_agents.DEFAULTS)}")
    a = p.parse_args(argv)
    cfg = PursuitConfig()
    if a.config:
        with open(a.config) as f:
            cfg = PursuitConfig.from_dict(json.load(f))
    overrides = {}
    for item in a.set:
        key, _, value = item.partition("=")
        overrides[key] = json.loads(value)
    meta = rllib_agents.train(a.timesteps, seed=a.seed, out=a.out, config=cfg,
                              env_runners=a.env_runners, ray_address=a.ray_address, **overrides)
    print(f"saved {a.out} (RLlib PPO, {meta['agent_steps']:,} agent-steps = {meta['env_steps']:,} "
          f"env steps, {meta['env_runners']} env runners, {meta['wall_seconds']:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
