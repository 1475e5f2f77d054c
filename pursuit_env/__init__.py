"""pursuit_env: the multi-robot pursuit game of the paper, as a batched core and
PettingZoo / Gymnasium environments.

- :func:`parallel_env` -- PettingZoo ``ParallelEnv`` (one world).
- :func:`env` / :func:`raw_env` -- the AEC version (wrapped / unwrapped).
- :class:`BatchedPursuit` -- B worlds stepped at once; the single source of the rules.
- ``gymnasium.make("pursuit_env:pursuit_env/Pursuit-v0")`` -- one learning predator (the
  ``pursuit_env:`` prefix imports this package first, so it works in a fresh process).
"""

from __future__ import annotations

from typing import Any

from pursuit_env import threads as _threads

_threads.configure()  # before numba starts its thread pool (see pursuit_env.threads)

from pursuit_common.numba_cache import register as _register_numba_cache  # noqa: E402

_register_numba_cache(__name__, __file__)  # before any kernel of this package loads its cache

import gymnasium  # noqa: E402
from pettingzoo import AECEnv  # noqa: E402
from pettingzoo.utils import parallel_to_aec, wrappers  # noqa: E402

from pursuit_env.config import PursuitConfig  # noqa: E402
from pursuit_env.core import BatchedPursuit, StepOutput, WorldState  # noqa: E402
from pursuit_env.parallel import PursuitParallelEnv, metadata  # noqa: E402

__all__ = [
    "BatchedPursuit",
    "PursuitConfig",
    "PursuitParallelEnv",
    "StepOutput",
    "WorldState",
    "env",
    "metadata",
    "parallel_env",
    "raw_env",
]


def parallel_env(**kwargs: Any) -> PursuitParallelEnv:
    """The PettingZoo ParallelEnv; keywords: ``render_mode`` and the game's options."""
    return PursuitParallelEnv(**kwargs)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC env without PettingZoo's safety wrappers."""
    return parallel_to_aec(PursuitParallelEnv(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC env with PettingZoo's standard wrappers (order enforcing, asserts)."""
    e = raw_env(**kwargs)
    e = wrappers.AssertOutOfBoundsWrapper(e)
    return wrappers.OrderEnforcingWrapper(e)


if "pursuit_env/Pursuit-v0" not in gymnasium.registry:
    gymnasium.register(
        id="pursuit_env/Pursuit-v0",
        entry_point="pursuit_env.gym_view:PursuitGymEnv",
        max_episode_steps=None,
    )
