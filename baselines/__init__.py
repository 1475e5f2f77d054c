"""baselines: scripted predator teams and Stable-Baselines3 agents on the same game."""

import pursuit_env  # noqa: F401 - registered first: this package's kernels inline the game's
from pursuit_common.numba_cache import register as _register_numba_cache

_register_numba_cache(__name__, __file__, depends=("pursuit_env",))
