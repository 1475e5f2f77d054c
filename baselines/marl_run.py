"""The MARL training run's per-iteration work, as a BenchMARL :class:`Callback`.

BenchMARL's ``Experiment.run()`` owns the loop (collect one batch, train on it,
anneal exploration, update the collector's policy); :class:`RunCallback` hooks
into it through BenchMARL's public callback API only:

- ``on_batch_collected``: the iteration's training return;
- ``on_train_end`` (the last hook before the next collection): the iteration's
  row of ``metrics.csv``, the held-out evaluation every ``eval_every``
  iterations, the curriculum's next stage, the checkpoint (every
  ``checkpoint_seconds``, on the last iteration and on SIGINT / SIGTERM), the stop;
  and the seed of the next iteration (below);
- ``on_state_dict`` / ``on_load_state_dict``: the optimisers' state, which
  BenchMARL's ``state_dict`` leaves out (Adam's moments), in and out of the checkpoint.

Why each iteration reseeds: ``Experiment.run()`` seeds every generator from the
experiment's ``seed`` before its loop, so a resumed run would draw other random
numbers than the uninterrupted one. Instead iteration ``k`` always starts from
:func:`iteration_seed` ``(seed, k)``: the callback reseeds at the end of each
iteration and a resume sets the experiment's seed to that of its first iteration,
so both runs draw the same numbers.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from typing import Any

from benchmarl.experiment.callback import Callback

from pursuit_common.signals import RunInterrupted

_GOLDEN = 0x9E3779B97F4A7C15


def iteration_seed(seed: int, iteration: int) -> int:
    """The seed every generator starts iteration ``iteration`` from (SplitMix64 of both)."""
    z = (seed * _GOLDEN + (iteration + 1) * 0xBF58476D1CE4E5B9) % 2**64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) % 2**64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) % 2**64
    return (z ^ (z >> 31)) % 2**31  # torch.manual_seed and numpy take 32 bits


class RunCallback(Callback):
    """The trainer's hooks into ``Experiment.run()`` (see the module docstring).

    Args:
        run: the run's plan and state (:class:`baselines.marl.RunPlan`): stages,
            iterations, rows, cost, stop signals, progress bar.
        evaluate: ``evaluate(experiment) -> {"team_reward": ..., "capture_rate": ...}``.
        checkpoint: ``checkpoint(experiment, iteration)`` writes ``checkpoint.pt``.
        set_stage: ``set_stage(experiment, k)`` makes the env play stage ``k``.
    """

    def __init__(self, run: Any, evaluate: Callable[[Any], dict[str, float]],
                 checkpoint: Callable[[Any, int], None], set_stage: Callable[[Any, int], None]
                 ) -> None:
        super().__init__()
        self.run, self.evaluate, self.checkpoint, self.set_stage = run, evaluate, checkpoint, set_stage
        self.train_return = 0.0

    def __getstate__(self) -> dict[str, Any]:
        # BenchMARL pickles its callbacks into the (scratch) experiment folder's
        # config.pkl; the run's live objects (signals, bar, experiment) stay out.
        return {}

    def on_batch_collected(self, batch: Any) -> None:
        """The training return of the iteration: reward summed over steps and predators, per world."""
        self.train_return = float(batch.get(("next", "agents", "reward")).sum()) / self.run.cfg.n_worlds

    def on_train_end(self, training_td: Any, group: str) -> None:
        """The end of one iteration (see the module docstring)."""
        exp, run = self.experiment, self.run
        if group != list(exp.train_group_map)[-1]:
            return
        it = exp.n_iters_performed  # BenchMARL counts the iteration after this hook
        td = training_td.float().mean()
        losses = {k: float(v) for k, v in td.items() if k.startswith("loss") and v.numel() == 1}
        row = run.row(it, self.train_return, losses)
        if (it + 1) % run.cfg.eval_every == 0 or it + 1 == run.total:
            ev = self.evaluate(exp)
            row.update({f"eval_{key}": round(v, 4) for key, v in ev.items()})
            if run.bar is not None:
                run.bar.set_postfix(team_reward=f"{ev['team_reward']:.1f}",
                                    capture=f"{ev['capture_rate']:.0%}")
        run.rows.append(row)
        if run.bar is not None:
            run.bar.update(run.agent_per_it)
        if it + 1 < run.total and run.stage_of(it + 1) != run.stage_of(it):
            self.set_stage(exp, run.stage_of(it + 1))
            if run.bar is not None:
                run.bar.set_description(run.describe(run.stage_of(it + 1)))
        stop = run.stop.requested
        if stop or run.checkpoint_due() or it + 1 == run.total:
            self.checkpoint(exp, it + 1)
        if stop:
            raise RunInterrupted(
                f"stopped by {signal.Signals(stop).name}: checkpoint written at iteration {it + 1}; "
                f"resume with: pursuit baseline train {run.cfg.algo} --out {run.out} --resume", stop)
        from benchmarl.utils import seed_everything

        seed_everything(iteration_seed(run.cfg.seed, it + 1))

    def on_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Add the optimisers' state; keep only the filled part of each replay buffer."""
        exp = self.experiment
        state_dict["optimizers"] = {g: {k: o.state_dict() for k, o in opts.items()}
                                    for g, opts in exp.optimizers.items()}
        for g in exp.replay_buffers:
            state_dict[f"buffer_{g}"] = trim_buffer(state_dict.get(f"buffer_{g}"))

    def on_load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore the optimisers' state saved by :meth:`on_state_dict`."""
        for g, opts in self.experiment.optimizers.items():
            for k, o in opts.items():
                o.load_state_dict(state_dict["optimizers"][g][k])


def _map_tensors(obj: Any, fn: Callable[[Any], Any]) -> Any:
    import torch

    if isinstance(obj, torch.Tensor):
        return fn(obj)
    if isinstance(obj, dict):
        return {k: _map_tensors(v, fn) for k, v in obj.items()}
    return obj


def trim_buffer(state: Any) -> Any:
    """A replay buffer's state with its storage cut to the filled entries.

    TorchRL preallocates the whole memory (``buffer_frames`` entries, about 1.5 GB at
    QMIX's default); only the first ``_len`` hold data, so only those are saved, with
    the full size beside them for :func:`pad_buffer`.
    """
    store = state.get("_storage") if isinstance(state, dict) else None
    if not isinstance(store, dict) or not isinstance(store.get("_storage"), dict):
        return state
    n = int(store.get("_len", 0))
    sizes = []

    def cut(t: Any) -> Any:
        sizes.append(int(t.shape[0]) if t.ndim else 0)
        return t[:n].clone() if t.ndim else t

    trimmed = _map_tensors(store["_storage"], cut)
    return {**state, "_storage": {**store, "_storage": trimmed,
                                  "_max_size": max(sizes, default=0)}}


def pad_buffer(state: Any) -> Any:
    """The inverse of :func:`trim_buffer`: the storage back at its full size (zeros after
    the filled entries, which the sampler never reads)."""
    import torch

    store = state.get("_storage") if isinstance(state, dict) else None
    if not isinstance(store, dict) or "_max_size" not in store:
        return state
    size = int(store["_max_size"])

    def grow(t: Any) -> Any:
        if not t.ndim:
            return t
        full = torch.zeros((size, *t.shape[1:]), dtype=t.dtype)
        full[:t.shape[0]] = t
        return full

    rest = {k: v for k, v in store.items() if k != "_max_size"}
    return {**state, "_storage": {**rest, "_storage": _map_tensors(store["_storage"], grow)}}


def now_cost(cost: dict[str, float], t0: float, c0: float) -> dict[str, float]:
    """``cost`` plus the wall and CPU time since ``t0`` / ``c0``."""
    return {"wall_seconds": cost["wall_seconds"] + time.time() - t0,
            "cpu_seconds": cost["cpu_seconds"] + time.process_time() - c0}


__all__ = ["RunCallback", "iteration_seed", "now_cost", "pad_buffer", "trim_buffer"]
