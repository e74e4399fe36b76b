"""Process pools whose workers never outlive the process that started them.

A :class:`concurrent.futures.ProcessPoolExecutor` worker notices that its parent is gone only
when it next talks to it, so a killed ``compute_spectra`` (or ``train.py`` during first-use
preparation) left its workers computing for a minute or more. :class:`WorkerPool` closes the
three ways that happens:

* parent killed (SIGKILL, a crash): every worker asks the kernel to send it SIGKILL when its
  parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``), and where that is unavailable a daemon
  thread in the worker polls ``os.getppid()`` once per second;
* parent asked to stop (SIGTERM): while the pool is open, a SIGTERM handler in the parent
  kills the workers, then lets the signal do what it did before (the previous handler, or
  the default: terminate);
* an exception or Ctrl-C in the parent: leaving the ``with`` block with an exception kills
  the workers instead of waiting for their running tasks. Workers ignore SIGINT, so Ctrl-C
  in a terminal (sent to the whole process group) is handled once, by the parent.

Workers are forked where the platform allows it (no re-import; substituted functions in
tests stay substituted). They hold no open files of the parent's: callers open HDF5 files
only in the parent (see :mod:`spec2shape.data.spectra`).
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

log = logging.getLogger(__name__)

__all__ = ["WorkerPool"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_POLL_SECONDS = 1.0


def _exit_with_parent(parent_pid: int) -> None:
    """Make this (worker) process die as soon as ``parent_pid`` is no longer its parent."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    # The parent may have died before prctl took effect: then we are already re-parented.
    if os.getppid() != parent_pid:
        os._exit(1)
    if not armed:

        def watch() -> None:
            while True:
                threading.Event().wait(_POLL_SECONDS)
                if os.getppid() != parent_pid:
                    os._exit(1)

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _init_worker(parent_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    # A forked worker inherits the parent's Python signal handlers, i.e. WorkerPool's SIGTERM
    # handler: restore the default so that SIGTERM simply ends a worker.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)


class WorkerPool(ProcessPoolExecutor):
    """A process pool whose workers exit when the parent dies, is terminated or fails.

    Use as a context manager (or call :meth:`shutdown` / :meth:`terminate`). While open, and
    when created in the main thread, the pool handles SIGTERM (see the module docstring).

    Parameters
    ----------
    workers : int
        Worker processes.
    initializer : callable, optional
        Run in every worker after it is set up, with ``initargs``.
    initargs : tuple
    """

    def __init__(self, workers: int, initializer: Callable | None = None, initargs: tuple = ()):
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
        super().__init__(
            max_workers=workers,
            mp_context=multiprocessing.get_context(method),
            initializer=_init_worker,
            initargs=(os.getpid(), initializer, tuple(initargs)),
        )
        self._previous_sigterm = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGTERM)
            if previous is not signal.SIG_IGN:
                self._previous_sigterm = previous
                signal.signal(signal.SIGTERM, self._on_sigterm)

    def _on_sigterm(self, signum, frame) -> None:
        log.warning("SIGTERM: stopping %d worker processes", len(self._worker_processes()))
        previous = self._previous_sigterm
        # Only kill here: shutting the executor down could wait on a lock that the
        # interrupted main thread holds.
        self._kill_workers()
        self._restore_sigterm()
        if callable(previous):
            previous(signum, frame)
        else:  # SIG_DFL (or None: a handler not installed from Python) -> terminate as usual
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)

    def _worker_processes(self) -> list:
        # ProcessPoolExecutor keeps its processes in _processes (pid -> Process) in every
        # CPython release that has it; Python 3.14 adds a public terminate_workers().
        return list((getattr(self, "_processes", None) or {}).values())

    def _restore_sigterm(self) -> None:
        if self._previous_sigterm is not None:
            if signal.getsignal(signal.SIGTERM) == self._on_sigterm:
                signal.signal(signal.SIGTERM, self._previous_sigterm)
            self._previous_sigterm = None

    def _kill_workers(self) -> None:
        for process in self._worker_processes():
            if process.is_alive():
                process.kill()

    def terminate(self) -> None:
        """Kill the workers now (running tasks are lost) and release the pool."""
        self._kill_workers()
        self._restore_sigterm()
        super().shutdown(wait=True, cancel_futures=True)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._restore_sigterm()
        super().shutdown(wait=wait, cancel_futures=cancel_futures)

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.terminate()
            return False
        return super().__exit__(exc_type, exc, tb)
