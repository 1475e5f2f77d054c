"""Thread settings that degrade gracefully on a busy machine.

numba's parallel kernels run on its ``omp`` threading layer (GNU OpenMP)
wherever it is available. By default OpenMP threads *spin* for a while at the
end of every parallel region, waiting for their peers; when other programs
keep the CPUs busy, a peer is descheduled and the spinning threads burn the
time slices it needs, so a threaded kernel can run several times slower than
a serial one. With a *passive* wait policy a waiting thread sleeps at once:
on idle CPUs that costs little, on busy ones it is what keeps the threaded
kernels near (or above) the serial speed (``benchmarks/bench_load.py``).

:func:`configure` sets the passive policy (``OMP_WAIT_POLICY=PASSIVE``, and
``KMP_BLOCKTIME=0`` for Intel's runtime) unless the variables are already
set; ``pursuit_env`` calls it on import, before numba starts its thread pool.
The runtime reads them once, when it is loaded: set your own values in the
environment before starting Python to override them, e.g.
``OMP_WAIT_POLICY=ACTIVE`` on a dedicated machine, or
``NUMBA_THREADING_LAYER=workqueue`` for numba's own (always passive) pool.
"""

from __future__ import annotations

import os

#: The defaults :func:`configure` applies (only where the variable is unset).
DEFAULTS = {"OMP_WAIT_POLICY": "PASSIVE", "KMP_BLOCKTIME": "0"}


def configure() -> dict[str, str]:
    """Apply :data:`DEFAULTS` where unset; return the values now in effect."""
    for key, value in DEFAULTS.items():
        os.environ.setdefault(key, value)
    return {key: os.environ[key] for key in DEFAULTS}
