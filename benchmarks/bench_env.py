"""Throughput of the pursuit env, side by side, as one markdown table.

Rows (agent-steps/s = predator actions applied per second):

- ``ParallelEnv``: ``pursuit_env.parallel_env()`` (20 predators, 10 x 10),
  random actions, the action dict built each step as a user would, reset at
  the end of each episode.
- ``BatchedPursuit`` at B = 1, 64, 1024: ``step(inplace=True)`` then
  ``observe(out=...)``, actions pre-generated, finished worlds auto-reset.
- ``pettingzoo.sisl.pursuit_v6``: ``parallel_env(n_pursuers=20)`` (its other
  defaults: 16 x 16, 30 evaders), the same random-action loop; skipped with a
  note when it cannot be imported.
- ``pure-Python dict env``: a plain dict/tuple torus env written below with the
  same rules (20 predators, 10 x 10, random order, sensors, fleeing prey,
  rewards), as a reference for what plain Python costs.

Each row is warmed up first (numba compiled, caches hot), then timed for about
``--seconds`` (default 2.5; ``--quick``: 0.3). The last column divides by the
process's CPU time instead of wall time. Run it on otherwise idle CPUs: when
other programs keep them busy, the threaded rows (numba's OpenMP layer, whose
threads spin-wait for descheduled peers) fall 10x or more; setting
``OMP_WAIT_POLICY=passive`` before starting Python limits that. Run::

    python benchmarks/bench_env.py [--quick] [--seconds S]
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import sys
import time
import warnings

import numpy as np

import pursuit_env
from pursuit_env import BatchedPursuit, PursuitConfig

N_PRED = 20


def timed(step, seconds: float) -> tuple[float, float]:
    """Call ``step()`` (which returns agent-steps done) for ~``seconds``.

    Returns agent-steps per wall-clock second and per CPU second of this
    process (all its threads): the second stays meaningful when other
    programs share the CPUs.
    """
    done = 0
    calls = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while True:
        done += step()
        calls += 1
        if calls % 8 == 0 and time.perf_counter() - t0 >= seconds:
            break
    return done / (time.perf_counter() - t0), done / max(time.process_time() - c0, 1e-9)


# ------------------------------------------------------------------------- rows
def bench_parallel_env(seconds: float) -> tuple[float, float]:
    env = pursuit_env.parallel_env()
    rng = np.random.default_rng(0)
    env.reset(seed=0)

    def step() -> int:
        if not env.agents:
            env.reset()
        actions = {agent: int(a) for agent, a in zip(env.agents, rng.integers(0, 5, N_PRED))}
        env.step(actions)
        return N_PRED

    timed(step, min(0.3, seconds))  # warm-up
    return timed(step, seconds)


def bench_core(n_worlds: int, seconds: float) -> tuple[float, float]:
    cfg = PursuitConfig()
    core = BatchedPursuit(cfg)
    state = core.reset(seed=0, n_worlds=n_worlds)
    rng = np.random.default_rng(0)
    n_pre = 64
    actions = rng.integers(0, 5, (n_pre, n_worlds, cfg.n_predators)).astype(np.int64)
    obs = np.empty((n_worlds, cfg.n_predators, cfg.obs_dim), np.float32)
    k = [0]

    def step() -> int:
        i = k[0]
        k[0] = i + 1
        _, out = core.step(state, actions[i % n_pre], inplace=True, validate=False)
        if out.truncated[0] or out.terminated.any():  # all worlds end together here
            core.reset_done(state, out.truncated | out.terminated)
        core.observe(state, out=obs)
        return n_worlds * cfg.n_predators

    timed(step, min(0.3, seconds))
    return timed(step, seconds)


def bench_pursuit_v6(seconds: float) -> tuple[float, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pettingzoo.sisl import pursuit_v6

        env = pursuit_v6.parallel_env(n_pursuers=N_PRED)
        rng = np.random.default_rng(0)
        env.reset(seed=0)

        def step() -> int:
            if not env.agents:
                env.reset()
            n = len(env.agents)
            env.step({agent: int(a) for agent, a in zip(env.agents, rng.integers(0, 5, n))})
            return n

        timed(step, min(0.3, seconds))
        return timed(step, seconds)


class DictPursuit:
    """The game in plain Python: tuples, dicts and sets, no numpy, no numba.

    Same rules as the package (random predator order, blocking, sensors r=2
    with the 32-input copy, fleeing prey with its tie order, f1 + f2), written
    the obvious way; a reference for the cost of a pure-Python env.
    """

    DIRS = ((0, -1), (0, 1), (-1, 0), (1, 0))

    def __init__(self, size: int = 10, n_pred: int = N_PRED, max_cycles: int = 20, seed: int = 0):
        self.h = self.w = size
        self.n = n_pred
        self.max_cycles = max_cycles
        self.rng = random.Random(seed)
        self.agents = [f"predator_{i}" for i in range(n_pred)]

    def reset(self) -> dict:
        cells = self.rng.sample([(r, c) for r in range(self.h) for c in range(self.w)], self.n + 1)
        self.pred = {a: cells[i] for i, a in enumerate(self.agents)}
        self.prey = cells[-1]
        self.t = 0
        return self.observe()

    def _cell(self, cell: tuple, d: int, k: int) -> tuple:
        dr, dc = self.DIRS[d]
        return ((cell[0] + dr * k) % self.h, (cell[1] + dc * k) % self.w)

    def _dist(self, a: tuple, b: tuple) -> int:
        dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
        return min(dr, self.h - dr) + min(dc, self.w - dc)

    def observe(self) -> dict:
        taken = set(self.pred.values())
        obs = {}
        for a, p in self.pred.items():
            cells = [self._cell(p, d, k) for d in range(4) for k in (1, 2)]
            bits = [1.0 if c in taken else 0.0 for c in cells]
            bits += [1.0 if c == self.prey else 0.0 for c in cells]
            obs[a] = bits + bits
        return obs

    def step(self, actions: dict) -> tuple:
        taken = set(self.pred.values())
        taken.add(self.prey)
        order = list(self.agents)
        self.rng.shuffle(order)
        for a in order:
            act = actions[a]
            if act:
                new = self._cell(self.pred[a], act - 1, 1)
                if new not in taken:
                    taken.discard(self.pred[a])
                    taken.add(new)
                    self.pred[a] = new
        preds = set(self.pred.values())
        seen = [c for c in (self._cell(self.prey, d, k) for d in range(4) for k in (1, 2))
                if c in preds]
        best, best_score = self.prey, -1
        for cand in [self._cell(self.prey, d, 1) for d in range(4)] + [self.prey]:
            if cand != self.prey and cand in preds:
                continue
            score = sum(self._dist(cand, s) for s in seen)
            if score > best_score:
                best, best_score = cand, score
        self.prey = best
        encircled = all(self._cell(self.prey, d, 1) in preds for d in range(4))
        rewards = {}
        for a, p in self.pred.items():
            adj = self._dist(p, self.prey) == 1
            rewards[a] = float(adj) + float(adj and encircled and actions[a] == 0)
        self.t += 1
        done = self.t >= self.max_cycles
        return self.observe(), rewards, done


def bench_dict_env(seconds: float) -> tuple[float, float]:
    env = DictPursuit()
    env.reset()
    rng = np.random.default_rng(0)
    done = [False]

    def step() -> int:
        if done[0]:
            env.reset()
        actions = {agent: int(a) for agent, a in zip(env.agents, rng.integers(0, 5, N_PRED))}
        done[0] = env.step(actions)[2]
        return N_PRED

    timed(step, min(0.3, seconds))
    return timed(step, seconds)


# ------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short run (~0.3 s a row)")
    ap.add_argument("--seconds", type=float, default=None, help="time per row (default 2.5)")
    args = ap.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else (0.3 if args.quick else 2.5)

    Rate = tuple[float, float] | None
    rows: list[tuple[str, str, Rate, str]] = []
    rows.append(("pursuit_env ParallelEnv", "1 world, dict actions", bench_parallel_env(seconds), ""))
    for b in (1, 64, 1024):
        how = "threaded" if b >= BatchedPursuit.parallel_min_worlds else "one thread"
        rows.append(("pursuit_env BatchedPursuit", f"B = {b} ({how})", bench_core(b, seconds), ""))
    try:
        v6 = bench_pursuit_v6(seconds)
        rows.append(("pettingzoo.sisl.pursuit_v6", "20 pursuers, 16x16, 30 evaders", v6, ""))
    except Exception as exc:  # noqa: BLE001 - any import/run failure means "skip"
        v6 = None
        rows.append(("pettingzoo.sisl.pursuit_v6", "skipped", None,
                     f"not runnable: {type(exc).__name__}: {exc}"))
    rows.append(("pure-Python dict env", "1 world, dict actions", bench_dict_env(seconds), ""))

    import numba

    print(f"# pursuit env throughput ({'quick, ' if args.quick else ''}{seconds:g} s a row; "
          f"{os.cpu_count()} CPUs, numba threads {numba.get_num_threads()} "
          f"({numba.threading_layer()}), Python {platform.python_version()}, "
          f"{platform.machine()}, load average {os.getloadavg()[0]:.2f})")
    print()
    print("| env | setting | agent-steps/s | vs pursuit_v6 | agent-steps per CPU-s | note |")
    print("|---|---|---:|---:|---:|---|")
    for name, setting, rate, note in rows:
        wall = f"{rate[0]:,.0f}" if rate else "-"
        cpu = f"{rate[1]:,.0f}" if rate else "-"
        ratio = f"{rate[0] / v6[0]:,.1f}x" if (rate and v6) else "-"
        print(f"| {name} | {setting} | {wall} | {ratio} | {cpu} | {note} |")
    targets = {"ParallelEnv": (rows[0][2][0], 150_000), "core B=1024": (rows[3][2][0], 10_000_000)}
    print()
    print("targets (wall clock): " + "; ".join(
        f"{k} {v:,.0f} {'>=' if v >= t else '<'} {t:,} ({'met' if v >= t else 'MISSED'})"
        for k, (v, t) in targets.items()))
    if os.getloadavg()[0] > 0.8 * (os.cpu_count() or 1):
        print("note: the CPUs were busy with other work during this run; wall-clock rates "
              "are lower than on an idle machine (see the per-CPU-second column).")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
