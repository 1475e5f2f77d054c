"""The generation loop: one loop for every way of running an evolution.

:func:`run_generations` steps an :class:`~evolution.trainer.Evolution` to a
target generation and calls its reporters: after every generation, at every
checkpoint, and at the end. ``pursuit evolve`` (``evolution.run``) reports to a
progress bar and a run folder; a sweep chunk (``evolution.experiments.chunk``)
to its snapshot and checkpoint files and the sweep's progress counter.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from evolution.trainer import Evolution


class Reporter:
    """Hooks of :func:`run_generations`; each does nothing unless overridden."""

    def start(self, evo: Evolution) -> None:
        """Before the first generation of this call (the evolution may be resumed)."""

    def generation(self, evo: Evolution, row: np.ndarray) -> None:
        """After each generation; ``row`` is its (R, 6) metrics row."""

    def checkpoint(self, evo: Evolution) -> None:
        """At each checkpoint: save whatever a restart needs."""

    def end(self, evo: Evolution) -> None:
        """After the last generation of this call (also after ``stop_after``)."""


def run_generations(evo: Evolution, generations: int, reporters: Sequence[Reporter] = (),
                    checkpoint_every: int = 0, stop_after: int | None = None,
                    should_stop: Callable[[], bool] | None = None) -> None:
    """Step ``evo`` until it has done ``generations`` generations.

    A checkpoint is taken every ``checkpoint_every`` generations (0: none)
    before the last, and once more at the end. ``stop_after`` ends the loop
    early (after a checkpoint) once that generation is reached, and so does
    ``should_stop()`` turning true (a signal, asked after every generation).
    """
    for r in reporters:
        r.start(evo)
    while evo.generation < generations:
        row = evo.step()
        for r in reporters:
            r.generation(evo, row)
        g = evo.generation
        early = (stop_after is not None and g >= stop_after) or bool(should_stop and should_stop())
        if early or (checkpoint_every and g % checkpoint_every == 0 and g < generations):
            for r in reporters:
                r.checkpoint(evo)
        if early:
            break
    else:
        for r in reporters:
            r.checkpoint(evo)
    for r in reporters:
        r.end(evo)


class ProgressBar(Reporter):
    """A tqdm bar with the live team reward and capture rate (last 200 generations, mean over the runs)."""

    def __init__(self, desc: str | None = None) -> None:
        self.desc, self.bar = desc, None

    def start(self, evo: Evolution) -> None:  # noqa: D102
        from tqdm import tqdm

        # The target and the label are the evolution's own: ``evolve METHOD`` by default.
        self.bar = tqdm(total=evo.config.generations, initial=evo.generation, unit="gen",
                        desc=self.desc or f"evolve {evo.config.method}", dynamic_ncols=True)

    def generation(self, evo: Evolution, row: np.ndarray) -> None:  # noqa: D102
        self.bar.update(1)
        g = evo.generation
        if g % 20 == 0:
            window = evo.metrics[:, max(0, g - 200): g].mean(axis=0)  # over the runs
            self.bar.set_postfix(team_reward=f"{window[:, 0].mean():.1f}",
                                 capture=f"{window[:, 5].mean():.0%}")

    def end(self, evo: Evolution) -> None:  # noqa: D102
        if self.bar is not None:
            self.bar.close()
