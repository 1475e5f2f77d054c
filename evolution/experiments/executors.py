"""Where chunks run: in this process, in a local process pool, or as Ray tasks.

Every executor runs the same :func:`~evolution.experiments.chunk.run_chunk` (or
the task function ``fn`` a caller passes: ``pursuit.learners`` runs its learner
tasks this way) and hands each result back to the driver (``on_done``), which
writes the chunk file; runs depend only on their seeds, so all executors give
identical files.

- ``local``, ``workers=1``: chunks one after another in this process.
- ``local``, ``workers=N``: a pool of N spawned processes (spawn, not fork:
  numba's thread pool is not fork-safe). Each worker uses ``threads`` numba
  threads (default 1: on a busy machine one process per core beats threads).
- ``ray``: ``ray.init(address=...)`` (a local instance when no address is
  given, with ``workers`` CPUs), one ``ray.remote`` task per chunk. A local
  instance runs with Ray's token authentication on (Ray >= 2.52:
  ``RAY_AUTH_MODE=token``, the token made by ``ray.init``), without the
  dashboard; Ray itself resolves a loopback node address to the machine's
  routable one, so the token is what keeps other clients out. A cluster given
  by ``--ray-address`` keeps its own settings (docs/experiments.md says what
  one needs).

Progress comes back through a queue as run-generations done.
"""

from __future__ import annotations

import queue as queue_mod
import socket
import sys
import time
from collections.abc import Callable
from typing import Any

from evolution.experiments.chunk import ChunkTask, run_chunk

EXECUTORS = ("local", "ray")
Done = Callable[[ChunkTask, dict[str, Any]], None]
Progress = Callable[[int], None]
#: What a task runs: ``fn(task, progress) -> result``; a module-level function (it is pickled
#: to the workers). ``None``: :func:`run_chunk`; other sweeps (``pursuit.learners``) pass theirs.
Work = Callable[[Any, Progress | None], dict[str, Any]]


def die_with_parent(parent: int) -> None:
    """Make this (pool worker) process end when process ``parent`` ends.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl``
    ``PR_SET_PDEATHSIG``); everywhere a daemon thread also checks every second
    that the parent is still this process's parent and exits otherwise, so a
    sweep killed with SIGKILL leaves no worker writing behind it.
    """
    import os
    import signal
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _queued_chunk(task: Any, q: Any, fn: Work | None = None) -> dict[str, Any]:
    return (fn or run_chunk)(task, (lambda n: q.put(n)) if q is not None else None)


def _drain(q: Any, progress: Progress | None) -> None:
    while True:
        try:
            n = q.get_nowait()
        except queue_mod.Empty:
            return
        except Exception:  # noqa: BLE001 - a Ray queue raises its own Empty
            return
        if progress:
            progress(int(n))


def run_local(tasks: list[ChunkTask], on_done: Done, workers: int = 1,
              progress: Progress | None = None, fn: Work | None = None) -> None:
    """Run ``tasks`` here (workers=1) or in a spawned process pool."""
    if workers <= 1 or len(tasks) <= 1:
        work = fn or run_chunk  # looked up at call time: a patched run_chunk is the one run
        for t in tasks:
            on_done(t, work(t, progress))
        return
    import multiprocessing as mp
    import os
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from multiprocessing.managers import SyncManager

    ctx = mp.get_context("spawn")
    # The progress queue's server and the pool's workers end with this process, even
    # when it is killed with SIGKILL (no cleanup code of ours runs then).
    manager = SyncManager(ctx=ctx)
    manager.start(die_with_parent, (os.getpid(),))
    with manager:
        q = manager.Queue()
        pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx,
                                   initializer=die_with_parent, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(_queued_chunk, t, q, fn): t for t in tasks}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                _drain(q, progress)
                for f in done:
                    on_done(futures[f], f.result())
            _drain(q, progress)
        except BaseException:
            # Ctrl-C (or a failed chunk): stop the workers, then let the interruption
            # through. The processes are taken before shutdown, which forgets them.
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                p.terminate()
            raise
        pool.shutdown(wait=True)


def check_ray_address(address: str, timeout: float = 5.0) -> None:
    """Fail fast, with a clear error, when nothing listens at a ``host:port`` address.

    ``ray.init`` waits a long time on an address where no cluster runs; a
    plain TCP connect answers in seconds. ``auto`` and addresses without a
    port are left to Ray.
    """
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(f"--ray-address {address}: no Ray cluster answers at "
                         f"{host or '127.0.0.1'}:{port} ({exc.strerror or exc})") from None


def local_ray_options(workers: int, ray_version: str) -> dict[str, Any]:
    """``ray.init`` keywords for a local, private instance: token auth on, no dashboard.

    Sets ``RAY_AUTH_MODE=token`` in this process's environment (inherited by the
    processes Ray starts) unless the variable is already set, where Ray
    supports it (2.52 and later).
    """
    import os

    parts = [int(x) if x.isdigit() else 0 for x in ray_version.split(".")[:2]]
    if tuple(parts + [0] * (2 - len(parts))) >= (2, 52):
        os.environ.setdefault("RAY_AUTH_MODE", "token")
    return {"num_cpus": max(1, workers), "include_dashboard": False, "log_to_driver": False}


def run_ray(tasks: list[ChunkTask], on_done: Done, workers: int = 1,
            progress: Progress | None = None, address: str | None = None,
            fn: Work | None = None) -> None:
    """Run ``tasks`` as Ray tasks (``ray.init(address)`` or a local instance)."""
    try:
        import ray
        from ray.util.queue import Queue
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'pursuit-toolkit[distributed]'"
                         ) from None
    started = False
    if not ray.is_initialized():
        if address:
            check_ray_address(address)
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(**local_ray_options(workers, getattr(ray, "__version__", "0")))
        started = True
    try:
        q = Queue()
        remote = ray.remote(num_cpus=1, max_retries=2)(_queued_chunk)
        refs = {remote.remote(t, q, fn): t for t in tasks}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            _drain(q, progress)
            for ref in done:
                on_done(refs[ref], ray.get(ref))
        time.sleep(0.1)
        _drain(q, progress)
        q.shutdown()
    finally:
        if started:
            ray.shutdown()


def run(tasks: list[ChunkTask], on_done: Done, executor: str = "local", workers: int = 1,
        progress: Progress | None = None, address: str | None = None,
        fn: Work | None = None) -> None:
    """Dispatch to :func:`run_local` or :func:`run_ray`; every task runs ``fn(task, progress)``."""
    if executor == "local":
        if address:
            raise ValueError("--ray-address needs --executor ray")
        run_local(tasks, on_done, workers, progress, fn)
    elif executor == "ray":
        run_ray(tasks, on_done, workers, progress, address, fn)
    else:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
