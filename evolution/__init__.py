"""evolution: descriptor-encoded networks and the paper's genetic algorithm."""

import pursuit_env  # noqa: F401 - registered first: this package's kernels inline the game's
from pursuit_common.numba_cache import register as _register_numba_cache

_register_numba_cache(__name__, __file__, depends=("pursuit_env",))
