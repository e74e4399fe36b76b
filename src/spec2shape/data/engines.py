"""Where :func:`spec2shape.data.spectra.compute_spectra` runs its per-shape work.

``compute_spectra`` reads a chunk of shapes, hands the chunk to an engine, writes the
chunk's rows and flags, and only then moves on (see its module docstring). The engine only
maps ``_one(vertices, faces, k, order, normalize, boundary) -> (evals | None, reason)`` over
the chunk, in order; everything that touches the file stays in the driver. So a killed driver
resumes exactly as with the local process pool, whatever ran the shapes.

Engines:

* ``"process"`` (default) — the local :class:`concurrent.futures.ProcessPoolExecutor` of
  ``compute_spectra`` itself (not in this module).
* ``"dask"`` — a `Dask distributed <https://distributed.dask.org>`_ cluster: either an
  existing one (``scheduler="tcp://host:8786"`` or a scheduler file written by
  ``dask scheduler --scheduler-file``, which is how dask-jobqueue / SLURM jobs meet their
  driver) or, without an address, a :class:`distributed.LocalCluster` of ``workers``
  single-threaded worker processes on the loopback interface, closed at the end.

Why Dask rather than Ray: the work is an embarrassingly parallel map of small NumPy tasks
(≈ 100 KB of vertices in, K floats out, ≈ 1 s each), which both do; Dask is pure Python on
PyPI (no native runtime or object store to deploy), its scheduler runs inside a login-node
process, and dask-jobqueue turns SLURM/PBS/SGE allocations into workers — the university
clusters the paper's datasets are prepared on. A Ray engine would be another class here.

Identity with the process engine: every task calls the same ``_one`` with single-threaded
BLAS (``threadpoolctl``), the same choice the process pool's initializer makes, so a shape
gives the same bits on either engine on the same machine (checked by the tests). Shared
faces are scattered to the workers once instead of travelling with every task.

Failures: an exception inside a shape is already a per-shape ``(None, reason)`` of
``_one``; a task lost with its worker (killed, out of memory) is retried by Dask on another
worker and, after ``distributed.scheduler.allowed-failures`` losses, recorded as that
shape's failure (``KilledWorker: …``) instead of aborting the run.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable, Iterator

import numpy as np
import threadpoolctl

log = logging.getLogger(__name__)

ENGINES = ("process", "dask")

# Seconds to wait for a scheduler (and, for a remote cluster, for a first worker).
CONNECT_TIMEOUT = 60.0


def _single_threaded(fn: Callable, *args):
    """Run ``fn(*args)`` with BLAS/OpenMP limited to one thread (one task per core)."""
    with threadpoolctl.threadpool_limits(limits=1):
        return fn(*args)


class DaskEngine:
    """Map per-shape tasks over a Dask distributed cluster (the ``--engine dask`` option).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:port``) or the path of its scheduler
        file. None starts a local cluster of ``workers`` processes on 127.0.0.1.
    workers : int
        Worker processes of the local cluster (ignored with ``scheduler``).
    shared_faces : ndarray, int, shape (m, 3), optional
        Faces of every shape whose ``faces`` argument is None; sent to each worker once.
    timeout : float
        Seconds to wait for the scheduler and for at least one worker.

    Attributes
    ----------
    n_workers : int
        Worker threads of the cluster when connected (sets the default chunk size).
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int = 1,
        shared_faces: np.ndarray | None = None,
        timeout: float = CONNECT_TIMEOUT,
    ):
        try:
            from distributed import Client, LocalCluster
        except ImportError as err:
            raise ImportError(
                "engine 'dask' needs Dask distributed: pip install 'spec2shape[distributed]' "
                "(or pip install distributed)"
            ) from err
        self.cluster = None
        if scheduler is None:
            self.cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            self.client = Client(self.cluster)
            where = f"local cluster {self.cluster.scheduler_address}"
        else:
            as_file = os.path.isfile(scheduler)
            try:
                self.client = Client(
                    scheduler_file=scheduler if as_file else None,
                    address=None if as_file else scheduler,
                    timeout=timeout,
                )
                self.client.wait_for_workers(1, timeout=timeout)
            except (OSError, TimeoutError) as err:
                raise ConnectionError(
                    f"engine 'dask': no scheduler with workers at {scheduler!r} within "
                    f"{timeout:g} s ({type(err).__name__}: {err}); start one (dask scheduler; "
                    "dask worker ADDRESS --nthreads 1) or pass no --scheduler for a local "
                    "cluster, see docs/datasets.md"
                ) from err
            where = f"scheduler {scheduler}"
        self.n_workers = max(1, sum(self.client.nthreads().values()))
        self._faces = None
        if shared_faces is not None:
            self._faces = self.client.scatter(shared_faces, broadcast=True, hash=False)
        log.info("engine dask: %s, %d worker thread(s)", where, self.n_workers)

    def map(self, fn: Callable, vertices: Iterable, faces: Iterable, *rest: Iterable) -> Iterator:
        """``fn(v, f, *r)`` for each shape, in order; a lost task yields ``(None, reason)``."""
        faces = [self._faces if f is None else f for f in faces]
        futures = self.client.map(_single_threaded, [fn] * len(faces), list(vertices), faces,
                                  *map(list, rest), pure=False)  # fmt: skip
        for future in futures:
            try:
                yield future.result()
            except Exception as exc:  # noqa: BLE001 - a lost shape is recorded, not fatal
                yield None, f"{type(exc).__name__}: {exc}"

    def shutdown(self, cancel_futures: bool = True) -> None:
        """Disconnect; a cluster started here is closed, an external one keeps running."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def terminate(self) -> None:
        """Stop at once (an interrupted driver): the client's pending tasks are released."""
        self.shutdown(cancel_futures=True)


def open_engine(
    engine: str, *, scheduler: str | None, workers: int, shared_faces: np.ndarray | None
) -> DaskEngine:
    """The non-default engine named ``engine`` (``"process"`` is ``compute_spectra``'s own)."""
    if engine == "dask":
        return DaskEngine(scheduler=scheduler, workers=workers, shared_faces=shared_faces)
    raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
