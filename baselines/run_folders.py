"""The output folders of ``pursuit baseline train``: what each learner writes, and how a
folder it wrote is recognised (:class:`pursuit_common.runfolder.Program`).

A learner trains only into an empty folder, or (``--resume``, ``--force``) into one
that the same learner wrote: a finished GA run, another learner's model or a user
folder holding files of the same names is refused in one line, untouched.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path
from typing import Any

from pursuit_common.runfolder import Program

#: Every file a MARL run (``baselines.marl.train``) writes into its folder.
MARL_FILES = ("config.json", "checkpoint.pt", "metrics.csv", "summary.json", "reward.png",
              "model.npz", "model.json")
#: Every name an SB3 run (``baselines.sb3_agents.train``) writes into its folder.
SB3_FILES = ("model.zip", "model.json", "metrics.csv", "tb")
#: Every name an RLlib PPO run (``baselines.rllib_agents.train``) writes into its folder.
RLLIB_FILES = ("checkpoint", "rllib.json")


def _json(path: Path) -> dict[str, Any] | None:
    """The JSON object at ``path``; None if it is absent, unreadable or not an object."""
    from pursuit_common.schema import read_json

    try:
        return read_json(path, kind=dict) if path.is_file() else None
    except ValueError:
        return None


def _marl_mine(algo: str, out: Path) -> bool:
    """Every identifying file in ``out`` is one ``algo``'s MARL run wrote (and one is there)."""
    ids = [n for n in ("config.json", "model.json") if (out / n).exists()]
    if not ids:  # a run killed before config.json: only its checkpoint says what it was
        return (out / "checkpoint.pt").is_file()
    for name in ids:
        d = _json(out / name)
        if d is None or d.get("algo") != algo or "stable_baselines3" in d:
            return False
    return True


def _sb3_mine(algo: str, out: Path) -> bool:
    """``out``'s ``model.json`` is the sidecar of an SB3 ``algo`` model; without one (a run
    killed before it saved), its TensorBoard folder holds only ``algo``'s runs."""
    if (out / "model.json").exists():
        d = _json(out / "model.json")
        return d is not None and d.get("algo") == algo and "stable_baselines3" in d
    tb = out / "tb"
    if not tb.is_dir() or tb.is_symlink():
        return False
    runs = [p.name for p in tb.iterdir()]
    return bool(runs) and all(re.fullmatch(rf"{algo}_[0-9]+", n) for n in runs)


def _rllib_mine(out: Path) -> bool:
    """``out``'s ``rllib.json`` is the sidecar of an RLlib PPO run (its policy id and Ray
    version); without one, a lone ``checkpoint`` folder of a run killed before it saved."""
    if (out / "rllib.json").exists():
        d = _json(out / "rllib.json")
        return d is not None and "policy_id" in d and "ray" in d
    return (out / "checkpoint").is_dir() and not (out / "checkpoint").is_symlink()


#: ``examples/rllib_ppo.py`` (``baselines.rllib_agents.train``) as a folder-writing program:
#: it trains only into an empty folder (an RLlib run has no resume).
RLLIB_PROGRAM = Program("rllib_ppo", RLLIB_FILES, mine=_rllib_mine, first="rllib.json",
                        resume_hint="give a new --out")


@cache
def program(algo: str) -> Program:
    """``pursuit baseline train ALGO`` as a folder-writing program."""
    name = f"pursuit baseline train {algo}"
    if algo not in ("ppo", "dqn"):  # every other learner is a MARL one
        return Program(name, MARL_FILES, mine=lambda out: _marl_mine(algo, out),
                       first="config.json", restartable=("config.json",),
                       resume_hint="give a new --out")
    return Program(name, SB3_FILES, mine=lambda out: _sb3_mine(algo, out), first="model.json",
                   temps=(".model.tmp.zip",),
                   resume_hint="pass --force to train again from scratch, or give a new --out")
