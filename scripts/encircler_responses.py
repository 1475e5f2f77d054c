"""What an evolved team does: its action for every single sensor input, and for none.

Reads a run folder (or ``team.npz``) of ``pursuit evolve`` and prints a Markdown
table: for the empty input and for each of the 16 sensor bits alone (another
robot or the prey 1 or 2 cells left / right / up / down), the actions whose
outputs tie for the maximum (a robot with ``ties="random"`` picks one of them
uniformly). Under ``paper32`` a sensor bit sets both of its copies.

    python scripts/encircler_responses.py RUN [--out docs/study/responses.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from evolution import layout as K
from evolution.network import decode, forward_reference
from evolution.teams import EvolvedTeam

ACTIONS = ("EAT", "left", "right", "up", "down")


def responses(team: EvolvedTeam, robot: int = 0) -> list[tuple[str, list[str]]]:
    """``(input label, tied best actions)`` for no input and each single sensor bit."""
    genome = team.genomes[robot if team.genomes.shape[0] > 1 else 0]
    m = decode(genome[None], team.spec, fold_copy=False).matrix(0)
    r = team.env.sensor_range
    labels = [f"{kind} {d}{k}" for kind in ("robot", "prey") for d in ("L", "R", "U", "D")
              for k in range(1, r + 1)]
    n = len(labels)
    rows = []
    for bit in [None, *range(n)]:
        x = np.zeros(K.N_INPUT)
        if bit is not None:
            x[bit] = 1.0
            if team.env.observation_mode.duplicated:
                x[n + bit] = 1.0
        out = forward_reference(m, x, team.spec.activation, team.spec.bias)
        best = [ACTIONS[i] for i in np.flatnonzero(np.isclose(out, out.max()))]
        rows.append(("nothing" if bit is None else labels[bit], best))
    return rows


def main() -> None:
    """Print (and optionally write) the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("team", help="run folder or team.npz")
    p.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    a = p.parse_args()
    team = EvolvedTeam.load(a.team)
    lines = ["| sensed (alone) | action(s) |", "|---|---|"]
    lines += [f"| {label} | {' / '.join(best)} |" for label, best in responses(team)]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
