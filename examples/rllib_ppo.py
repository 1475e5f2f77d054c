"""Train the shared PPO policy with RLlib on several env runners, then score it.

Needs ``pip install -e ".[rl,integrations]"`` (ray[rllib]). On one machine this
starts a local Ray; ``--ray-address auto`` joins a running cluster instead
(install this package on every node). The saved folder is a team for
``pursuit eval`` and ``pursuit compare``:

    python examples/rllib_ppo.py --timesteps 2000000 --env-runners 2 --sample-timeout 300 --out runs/rllib_ppo
    pursuit eval runs/rllib_ppo --episodes 1000 --trust-model
    pursuit compare --teams "greedy,RLlib PPO=runs/rllib_ppo" --trust-model --out runs/compare_rllib

It stops with one line on stderr and a non-zero exit code after
``--max-stalled-iterations`` iterations in a row that sampled nothing (each
sampling round waits ``--sample-timeout`` seconds for the env runners);
SIGINT or SIGTERM ends the current iteration, saves the checkpoint and exits
with 130 / 143. Ray is shut down on every exit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from baselines import rllib_agents
from baselines.cli import load_config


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
    p.add_argument("--sample-timeout", type=float, default=None, metavar="SECONDS",
                   help=f"RLlib's sample_timeout_s: how long a sampling round waits for the env "
                        f"runners (default {rllib_agents.DEFAULTS['sample_timeout_s']:g})")
    p.add_argument("--max-stalled-iterations", type=int,
                   default=rllib_agents.MAX_STALLED_ITERATIONS, metavar="N",
                   help="stop with an error after N iterations in a row without a sampled "
                        f"agent-step (default {rllib_agents.MAX_STALLED_ITERATIONS})")
    a = p.parse_args(argv)
    from baselines.run_folders import RLLIB_PROGRAM
    from evolution.runfolder import RunInterrupted
    from pursuit_common.runfolder import locked

    try:
        cfg = load_config(a.config)
        overrides = {}
        for item in a.set:
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
            try:
                overrides[key] = json.loads(value)
            except json.JSONDecodeError:
                raise ValueError(f"--set {key}: {value!r} is not a JSON value") from None
        if a.sample_timeout is not None:
            overrides["sample_timeout_s"] = a.sample_timeout
        # Claimed like every trainer's folder: a non-empty --out (a finished run, another
        # program's or a user's files) is refused untouched; one run at a time holds it.
        with locked(Path(a.out), RLLIB_PROGRAM, fresh=True):
            meta = rllib_agents.train(a.timesteps, seed=a.seed, out=a.out, config=cfg,
                                      env_runners=a.env_runners, ray_address=a.ray_address,
                                      max_stalled_iterations=a.max_stalled_iterations,
                                      **overrides)
    except (ValueError, OSError, rllib_agents.NoProgress) as exc:
        print(f"rllib_ppo: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2 if not isinstance(exc, rllib_agents.NoProgress) else 1
    except RunInterrupted as exc:
        print(f"rllib_ppo: {exc.message}", file=sys.stderr)
        return exc.exit_code
    print(f"saved {a.out} (RLlib PPO, {meta['agent_steps']:,} agent-steps = {meta['env_steps']:,} "
          f"env steps, {meta['env_runners']} env runners, {meta['wall_seconds']:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
