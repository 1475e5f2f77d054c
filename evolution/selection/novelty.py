"""Team-level novelty search on the 2-D area tournament.

Each evaluated genome's *behaviour* is its team's mean team reward and capture
rate (in percent) over its episodes (class evaluation). The tournament of
``tournament-2d`` then selects on ``fitness + NOVELTY_WEIGHT * novelty``, where
novelty is the mean Euclidean distance of a genome's behaviour to its
:data:`NEIGHBOURS` nearest among the other genomes of the same tournament. A
team that behaves unlike the others (captures where they ride) is worth more
than its fitness alone, which pays for the stepping stones that riding
outscores. Novelty is measured within the generation's tournament, so the
method keeps no archive and resumes bit-exactly like ``tournament-2d``.
"""

from __future__ import annotations

import numpy as np

from evolution.selection.base import GAState, register
from evolution.selection.tournament_2d import AreaTournament

NOVELTY_WEIGHT = 1.0
NEIGHBOURS = 3


def novelty(behaviour: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """(R, K) mean distance of each behaviour (R, K, D) to its ``k`` nearest others."""
    d = np.linalg.norm(behaviour[:, :, None, :] - behaviour[:, None, :, :], axis=3)
    d = np.sort(d, axis=2)[:, :, 1 : k + 1]  # column 0 is the genome itself
    return d.mean(axis=2)


@register("novelty")
class NoveltyTournament(AreaTournament):
    """``tournament-2d`` selecting on fitness plus behavioural novelty (class evaluation)."""

    needs_class_evaluation = True
    remembers_fitness = False  # a score is relative to the tournament it was drawn in

    def score(self, state: GAState, asked: np.ndarray, evaluation) -> np.ndarray:  # noqa: ANN001
        """``fitness + NOVELTY_WEIGHT * novelty`` of the asked genomes, (R, 16)."""
        if evaluation.behaviour is None:
            raise ValueError("method 'novelty' needs evaluation 'class' (per-genome behaviour)")
        b = evaluation.behaviour[:, :, :2] * np.array([1.0, 100.0])  # reward, capture %
        return evaluation.fitness + NOVELTY_WEIGHT * novelty(b)
