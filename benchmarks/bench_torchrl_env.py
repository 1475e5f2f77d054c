"""Throughput of the pursuit game through TorchRL, side by side, as one markdown table.

Rows (agent-steps/s = predator actions applied per second; the default game: 20
predators, 10 x 10, 20-step episodes; random actions; every route auto-resets):

- ``ParallelEnv``: ``pursuit_env.parallel_env()`` with the action dict built each step.
- ``PettingZooWrapper``: TorchRL's wrapper over that ParallelEnv (``categorical_actions``,
  no mask), stepped with ``step_and_maybe_reset``.
- ``PursuitTorchEnv`` at B = 1, 64, 512, 4096: the native batched env of
  ``baselines.torchrl_env`` (one call steps B worlds), with ``step_and_maybe_reset``.

Each row is warmed up, then timed for about ``--seconds`` (default 2; ``--quick``:
0.3). numba runs on one thread, as in the trainers (its OpenMP pool contends with
torch's). Run on otherwise idle CPUs::

    python benchmarks/bench_torchrl_env.py [--quick] [--seconds S]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import numpy as np

import pursuit_env  # noqa: F401 - OpenMP's passive wait before torch loads

N_PRED = 20


def _time(step, seconds: float) -> tuple[float, float, int]:
    for _ in range(3):
        step()
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        step()
        n += 1
    return time.perf_counter() - t0, time.process_time() - c0, n


def bench_parallel(seconds: float) -> tuple[float, float]:
    env = pursuit_env.parallel_env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step() -> None:
        if not env.agents:
            env.reset()
        a = rng.integers(0, 5, N_PRED)
        env.step({agent: int(a[i]) for i, agent in enumerate(env.agents)})

    wall, cpu, n = _time(step, seconds)
    return n * N_PRED / wall, n * N_PRED / cpu


def bench_wrapper(seconds: float) -> tuple[float, float]:
    import torch
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = PettingZooWrapper(env=pursuit_env.parallel_env(), use_mask=False,
                                categorical_actions=True, seed=0)
    td = env.reset()
    group = next(iter(env.group_map))

    def step() -> None:
        nonlocal td
        td[group, "action"] = torch.randint(0, 5, (N_PRED,))
        _, td = env.step_and_maybe_reset(td)

    wall, cpu, n = _time(step, seconds)
    return n * N_PRED / wall, n * N_PRED / cpu


def bench_native(b: int, seconds: float) -> tuple[float, float]:
    import torch

    from baselines.torchrl_env import PursuitTorchEnv

    env = PursuitTorchEnv(b, seed=0)
    td = env.reset()

    def step() -> None:
        nonlocal td
        td["agents", "action"] = torch.randint(0, 5, (b, N_PRED))
        _, td = env.step_and_maybe_reset(td)

    wall, cpu, n = _time(step, seconds)
    return n * b * N_PRED / wall, n * b * N_PRED / cpu


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    seconds = 0.3 if a.quick else a.seconds
    import numba
    import torch

    numba.set_num_threads(1)
    torch.set_num_threads(1)
    rows = [("ParallelEnv", 1, *bench_parallel(seconds))]
    rows.append(("TorchRL PettingZooWrapper(ParallelEnv)", 1, *bench_wrapper(seconds)))
    for b in (1, 64, 512, 4096):
        rows.append(("PursuitTorchEnv (native, batched)", b, *bench_native(b, seconds)))
    wrapper = rows[1][2]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load "
          f"{load:.1f}; torch {torch.__version__}; command: python benchmarks/bench_torchrl_env.py")
    print()
    print("| route | worlds | agent-steps/s | per CPU-s | vs wrapper |")
    print("|---|---:|---:|---:|---:|")
    for name, b, wall, cpu in rows:
        print(f"| {name} | {b} | {wall:,.0f} | {cpu:,.0f} | {wall / wrapper:,.1f}x |")


if __name__ == "__main__":
    main()
