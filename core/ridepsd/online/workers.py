"""Worker processes that never outlive the process that started them.

:func:`worker_pool` is a :class:`concurrent.futures.ProcessPoolExecutor` whose workers

- die with their parent, whatever ends it (SIGKILL and the OOM killer included): on
  Linux the kernel sends them SIGKILL when the parent goes (``PR_SET_PDEATHSIG``), and
  everywhere a watchdog thread ends a worker whose parent process has changed;
- end on SIGTERM (the default action, not a handler inherited from the parent, such as
  a ROS node's shutdown handler that would make them ignore it) and ignore SIGINT (a
  Ctrl-C on the terminal reaches the whole process group; the parent decides);
- run their BLAS on one thread each (:func:`single_blas_thread`).

:func:`terminate_workers` ends a pool's workers at once (cancellation, Ctrl-C), rather
than waiting for the tasks they are running.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor

from threadpoolctl import threadpool_limits

__all__ = ["single_blas_thread", "terminate_workers", "worker_pool"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCHDOG_S = 0.5
_TERMINATE_WAIT_S = 10.0  # SIGTERM ends a worker at once; this only bounds a wedged one


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        threading.Event().wait(_WATCHDOG_S)


def single_blas_thread():
    """Run this process's BLAS on one thread from now on (or, used as a context manager,
    inside the ``with`` block only).

    For processes whose products are small or that already run one per core: a
    precompute worker (two workers with OpenBLAS's helper threads each spend several
    times a grid speed's CPU) and the node (its queries are matrix-vector products,
    after each of which OpenBLAS's helper thread spins; figures in docs/performance.md).
    Set at run time with ``threadpoolctl``, which finds the BLAS library numpy loaded;
    an environment variable cannot once numpy is imported (a forked worker inherits
    the parent's BLAS). The node, its offline analysis and the fleet's workers all run
    on one thread, so they add in the same order and agree to the last bit.
    """
    return threadpool_limits(limits=1, user_api="blas")


def _initialise(parent_pid: int) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    single_blas_thread()


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """A process pool of ``jobs`` workers bound to this process (see the module docstring).

    Linux's death signal follows the *thread* that started a worker: keep the pool
    within the thread that created it (as :meth:`ridepsd.online.predictor.Predictor.prepare`
    does), or a worker is ended when that thread finishes.
    """
    return ProcessPoolExecutor(max_workers=jobs, initializer=_initialise, initargs=(os.getpid(),))


def terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Send SIGTERM to every worker of ``pool`` now (their running tasks are lost; the
    pool becomes broken and is then shut down by its owner). Call it from the thread
    that owns the pool, the one that shuts it down: both close the pool's pipes.

    A worker ended while it writes a result leaves part of a message in the pool's result
    pipe; the pool's manager thread would then wait for the rest forever, and with it
    this process at exit (``concurrent.futures`` joins that thread). Once the workers are
    gone, this process's own copy of the pipe's writing end is closed, so the manager
    reads end-of-file instead and marks the pool broken.

    Returns once the manager thread has released the pool's pipes: had the process
    begun to exit meanwhile, ``concurrent.futures``' exit hook (Python 3.11) could write
    to the wake-up pipe the manager is closing and print ``OSError: Bad file
    descriptor``.
    """
    stop = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:
        stop()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=_TERMINATE_WAIT_S)
    writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
    if writer is not None and not any(process.is_alive() for process in processes):
        writer.close()
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None and manager is not threading.current_thread():
        manager.join(timeout=_TERMINATE_WAIT_S)
