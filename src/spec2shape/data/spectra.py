"""Fill the ``evals`` of a dataset file with cubic-FEM Laplace–Beltrami spectra, resumably.

Work proceeds in chunks of rows. The parent process reads a chunk's meshes, the spectra are
computed in-process (``workers=1``) or by a process pool, and the parent writes the chunk's
rows, sets their ``evals_done`` flags and closes (flushes) the file before the next chunk.
HDF5 handles are therefore never open across a fork and never touched by a worker, and a
kill loses at most the chunks in flight; a rerun computes only rows not yet done. Each row is
an independent deterministic computation, so a resumed run gives the same values as an
uninterrupted one. Another process holding the file open (a training run, a reader) blocks
the write lock; the writer waits a little and then stops with an error naming the file.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import threadpoolctl
from tqdm.auto import tqdm

from spec2shape.data.engines import ENGINES, open_engine
from spec2shape.data.pool import WorkerPool
from spec2shape.data.progress import RemainingTime
from spec2shape.data.reader import describe_rows, invalid_evals
from spec2shape.data.store import ShapeGroup, open_dataset, read_failures, spec2shape_version
from spec2shape.errors import InputError
from spec2shape.geometry.checks import check_manifold
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

# How long a write waits for another process to release the file's HDF5 lock.
LOCK_WAIT_S = 30.0


def _open_for_update(path: Path, wait_s: float | None = None) -> h5py.File:
    """``h5py.File(path, "r+")``, waiting up to ``wait_s`` for another process's lock.

    HDF5 locks a file while any process has it open; a second opener for writing fails with
    ``BlockingIOError`` at once. The rows written so far are safe (chunks are flushed), so
    the error says to close the other process and rerun the same command, which resumes.
    """
    wait_s = LOCK_WAIT_S if wait_s is None else wait_s
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return h5py.File(path, "r+")
        except BlockingIOError as err:
            if time.monotonic() >= deadline:
                raise BlockingIOError(
                    err.errno,
                    f"{path} is open in another process (e.g. a training run or a reader), so "
                    f"its spectra cannot be written (waited {wait_s:g} s for the HDF5 lock). The "
                    "rows computed so far are saved: close the other process and rerun the same "
                    "command to resume.",
                ) from err
            time.sleep(0.5)


_NORMALIZE = ("none", "area")
# Faces shared by every main shape, installed once per worker process by the pool initializer
# so that tasks carry only vertices.
_WORKER_FACES: np.ndarray | None = None


class SpectraFailedError(RuntimeError):
    """Raised at the end of :func:`compute_spectra` when some shapes failed."""

    def __init__(self, message: str, report: SpectraReport):
        super().__init__(message)
        self.report = report


@dataclass
class SpectraReport:
    """Outcome of one :func:`compute_spectra` call.

    ``computed``: rows newly filled; ``skipped``: rows already done; ``failures``: group name
    ("/" or "variants/<name>") -> {row: reason}; ``seconds``: wall time.
    """

    computed: int = 0
    skipped: int = 0
    failures: dict[str, dict[int, str]] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def n_failed(self) -> int:
        return sum(len(v) for v in self.failures.values())


def _spectrum(
    vertices: np.ndarray, faces: np.ndarray, k: int, order: int, normalize: str, boundary: str
) -> np.ndarray:
    """λ1..λk of one mesh (module-level so tests can substitute it)."""
    from spec2shape.spectral import mesh_spectrum

    return mesh_spectrum(
        vertices.astype(np.float64), faces, k=k, order=order, normalize=normalize, boundary=boundary
    )


def _one(
    vertices: np.ndarray,
    faces: np.ndarray | None,
    k: int,
    order: int,
    normalize: str,
    boundary: str = "neumann",
) -> tuple[np.ndarray | None, str]:
    """Spectrum of one shape, or (None, reason) when it cannot be computed."""
    try:
        evals = np.asarray(
            _spectrum(
                vertices, _WORKER_FACES if faces is None else faces, k, order, normalize, boundary
            ),
            dtype=np.float64,
        )
        if evals.shape != (k,):
            raise InputError(f"mesh_spectrum returned shape {evals.shape}, expected ({k},)")
        if not np.isfinite(evals).all():
            raise InputError("mesh_spectrum returned NaN/inf eigenvalues")
        return evals, ""
    except Exception as exc:  # noqa: BLE001 - every per-shape failure is recorded, not fatal
        return None, f"{type(exc).__name__}: {exc}"


def _init_worker(shared_faces: np.ndarray | None) -> None:
    global _WORKER_FACES
    _WORKER_FACES = shared_faces
    # One process per core: keep BLAS/OpenMP in each worker single-threaded. Environment
    # variables are too late here (a forked worker inherits the parent's loaded BLAS), so the
    # thread pools are limited at run time; oversubscribed OpenBLAS threads busy-wait and
    # made two workers ~2.8x slower than one thread each (synthetic default on 2 cores: 4.5
    # vs 12-14 meshes/s).
    threadpoolctl.threadpool_limits(limits=1)


def _n_dofs(n_vertices: int, faces: np.ndarray, order: int) -> int:
    """Degrees of freedom of the P``order`` Lagrange space on a triangle mesh (an upper
    bound when some vertices are unreferenced)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    n_edges = len(np.unique(edges, axis=0)) if len(edges) else 0
    return int(n_vertices + (order - 1) * n_edges + (order - 1) * (order - 2) // 2 * len(faces))


def _check_k(path: Path, groups: list[ShapeGroup], k: int, order: int) -> None:
    """Refuse a ``k`` above what the smallest shape's discretisation can give (k + 1 <= its
    degrees of freedom: λ0 = 0 and λ1..λk), before anything in the file is changed."""
    with h5py.File(path, "r") as f:
        for group in groups:
            g = f[group.name]
            if group.shared:
                sizes = [(int(g["vertices"].shape[1]), g["faces"][()])]
            else:
                voff, foff = g["vertex_offsets"][()], g["face_offsets"][()]
                counts = np.diff(voff)
                # Every node count is >= the vertex count: only shapes with fewer vertices
                # than k + 1 need their edges counted. Rows without geometry (imported
                # spectra only, e.g. COMA's remeshed variants) have nothing to compute.
                small = np.nonzero((counts < k + 1) & (counts > 0))[0]
                sizes = [(int(counts[i]), g["faces"][foff[i] : foff[i + 1]]) for i in small]
            for n_vertices, faces in sizes:
                n = _n_dofs(n_vertices, faces, order)
                if k + 1 > n:
                    where = "" if group.name == "/" else f" ({group.name})"
                    raise InputError(
                        f"{path}{where}: --k {k} is too large: a shape of {n_vertices} vertices "
                        f"has {n} degrees of freedom at order {order}, so at most k={n - 1} "
                        f"non-zero eigenvalues; lower --k (the stored spectra are unchanged)."
                    )


def _prepare_evals(
    path: Path,
    groups: list[ShapeGroup],
    k: int,
    order: int,
    normalize: str,
    boundary: str,
    overwrite: bool,
) -> None:
    """Make every group's ``evals`` hold K=k columns of (order, normalize, boundary) spectra.

    Mixing settings is refused when some rows are already computed, unless ``overwrite``
    discards them.
    """
    with _open_for_update(path) as f:
        for group in groups:
            g = f[group.name]
            ds, done = g["evals"], g["evals_done"][()]
            stored = (
                int(ds.shape[1]),
                int(ds.attrs.get("order", 0)),
                str(ds.attrs.get("normalize", "none")),
                str(ds.attrs.get("boundary", "neumann")),
            )
            wanted = (k, order, normalize, boundary)
            where = "" if group.name == "/" else f" ({group.name})"
            if stored != wanted and done.any() and not overwrite:
                raise InputError(
                    f"{path}{where}: field 'evals' holds {int(done.sum())} spectra computed with "
                    f"K={stored[0]}, order={stored[1]}, normalize={stored[2]!r}, "
                    f"boundary={stored[3]!r}; requested K={k}, order={order}, "
                    f"normalize={normalize!r}, boundary={boundary!r}. Refusing to mix them: pass "
                    f"--overwrite-evals (overwrite_evals=True) to recompute every shape"
                )
            if overwrite or stored[0] != k:
                attrs = dict(ds.attrs)
                del g["evals"], g["evals_done"]
                ds = g.create_dataset("evals", data=np.full((group.n_shapes, k), np.nan))
                ds.attrs.update(attrs)
                g.create_dataset("evals_done", data=np.zeros(group.n_shapes, dtype=bool))
                if "evals_failure" in g:
                    del g["evals_failure"]
            ds.attrs.update(
                {
                    "discretisation": "fem",
                    # the settings a user mesh's spectrum must be computed with (runs.Run)
                    **SpectrumSettings(order, normalize, boundary).to_attrs(),
                    "K": k,
                    "spec2shape_version": spec2shape_version(),
                }
            )


def _reset_invalid(path: Path, groups: list[ShapeGroup]) -> int:
    """Clear ``evals_done`` of rows whose stored values are not a spectrum (NaN/inf,
    negative, unsorted; see :func:`spec2shape.data.reader.invalid_evals`); returns how many."""
    n_reset = 0
    with _open_for_update(path) as f:
        for group in groups:
            g = f[group.name]
            done = g["evals_done"][()]
            rows = np.unique(np.concatenate(list(invalid_evals(g["evals"][()]).values())))
            rows = rows[done[rows]]
            if rows.size:
                log.warning(
                    "%s %s: recomputing rows %s flagged done with invalid values",
                    path,
                    group.name,
                    describe_rows(rows),
                )
                done[rows] = False
                g["evals_done"][...] = done
                n_reset += rows.size
    return n_reset


def _read_chunk(path: Path, group: ShapeGroup, rows: np.ndarray):
    """Vertices (and per-shape faces unless shared) of ``rows`` of one group."""
    with h5py.File(path, "r") as f:
        g = f[group.name]
        if group.shared:
            return list(g["vertices"][rows]), [None] * len(rows)
        voff, foff = g["vertex_offsets"][()], g["face_offsets"][()]
        verts = [g["vertices"][voff[i] : voff[i + 1]] for i in rows]
        faces = [g["faces"][foff[i] : foff[i + 1]] for i in rows]
        return verts, faces


def _write_chunk(
    path: Path, group: ShapeGroup, rows: np.ndarray, values: np.ndarray, reasons: list[str]
) -> None:
    ok = np.array([not r for r in reasons])
    with _open_for_update(path) as f:
        g = f[group.name]
        g["evals"][rows] = values
        if any(reasons) or "evals_failure" in g:
            if "evals_failure" not in g:
                g.create_dataset(
                    "evals_failure",
                    data=np.full(group.n_shapes, "", dtype=object),
                    dtype=h5py.string_dtype(),
                )
            g["evals_failure"][rows] = np.array(reasons, dtype=object)
        # Flags last: a row counts as done only once its values are on disk.
        g["evals_done"][rows] = ok
        f.flush()


def compute_spectra(
    path: str | os.PathLike,
    *,
    order: int = 3,
    k: int | None = None,
    workers: int = 1,
    chunk_size: int | None = None,
    allow_failures: bool = False,
    progress: bool = True,
    normalize: str = "none",
    boundary: str = "neumann",
    overwrite_evals: bool = False,
    recompute_invalid: bool = False,
    engine: str = "process",
    scheduler: str | None = None,
) -> SpectraReport:
    """Compute λ1..λk of every main shape and every variant of a dataset file, in place.

    Parameters
    ----------
    path : path-like
        Dataset file written by :func:`spec2shape.data.store.write_dataset`.
    order : {1, 2, 3}
        Lagrange FEM degree (3 = cubic, the paper's setting).
    k : int, optional
        Eigenvalues per shape; default the file's K.
    workers : int
        Processes; 1 computes in this process. With ``engine="dask"`` and no ``scheduler``:
        the worker processes of the local Dask cluster.
    chunk_size : int, optional
        Rows written (and flagged done) together; default ``8 *`` the workers (of the
        cluster, with ``engine="dask"``).
    allow_failures : bool
        Return normally even if some shapes failed (their rows stay NaN / not done).
    progress : bool
        Show a tqdm progress bar.
    normalize : {"none", "area"}
        Passed to ``mesh_spectrum`` (``"area"``: λ·area, ShapeDNA).
    boundary : {"neumann", "dirichlet"}
        Boundary condition on open boundaries, passed to ``mesh_spectrum`` and stored in the
        ``boundary`` attribute of ``evals`` (Dirichlet needs every shape to have a boundary;
        a closed shape then fails with that reason).
    overwrite_evals : bool
        Discard stored spectra and recompute all; required when ``k``/``order``/``normalize``/
        ``boundary`` differ from what the file already holds.
    recompute_invalid : bool
        Also recompute rows flagged done whose values are NaN/inf, negative or unsorted (what
        the dataset reader refuses), e.g. written by an older version or an import.
    engine : {"process", "dask"}
        Who computes the shapes (:mod:`spec2shape.data.engines`): the local process pool,
        or a Dask distributed cluster; the results are identical.
    scheduler : str, optional
        ``engine="dask"`` only: the scheduler's address or scheduler file; default a local
        cluster of ``workers`` processes.

    Returns
    -------
    SpectraReport

    Raises
    ------
    SpectraFailedError
        If some shapes failed and ``allow_failures`` is False (after all others are written).
    ValueError
        On bad arguments, when stored spectra were computed with other settings, or when the
        shared faces are not a manifold mesh (checked before any spectrum is computed).
    """
    global _WORKER_FACES
    t0 = time.perf_counter()
    path = Path(path)
    if order not in (1, 2, 3):
        raise InputError(f"order must be 1, 2 or 3, got {order}")
    if normalize not in _NORMALIZE:
        raise InputError(f"normalize must be one of {_NORMALIZE}, got {normalize!r}")
    from spec2shape.spectral.boundary import check_boundary

    check_boundary(boundary, "compute_spectra")
    if workers < 1:
        raise InputError(f"workers must be >= 1, got {workers}")
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    if scheduler is not None and engine != "dask":
        raise InputError(f"scheduler={scheduler!r} needs engine='dask', got engine={engine!r}")
    with open_dataset(path, prepare_hint="write it first with a data_prep script") as ds:
        groups = ds.shape_groups()
        k = ds.K if k is None else int(k)
        shared_faces = ds.faces() if ds.shared_faces else None
    if k < 1:
        raise InputError(f"k must be >= 1, got {k}")
    if shared_faces is not None:
        # One check for all shapes (mesh_spectrum checks ragged shapes one by one).
        check_manifold(shared_faces, source=f"{path}: field 'faces' (shared by every shape)")
    _check_k(path, groups, k, order)  # before _prepare_evals can discard stored spectra
    _prepare_evals(path, groups, k, order, normalize, boundary, overwrite_evals)
    if recompute_invalid:
        _reset_invalid(path, groups)

    todo = {}
    report = SpectraReport()
    with h5py.File(path, "r") as f:
        for group in groups:
            done = f[group.name]["evals_done"][()]
            todo[group.name] = np.nonzero(~done)[0]
            report.skipped += int(done.sum())
    total = sum(len(rows) for rows in todo.values())
    log.info(
        "%s: %d spectra to compute (%d already done), k=%d, order=%d, %d worker(s)",
        path,
        total,
        report.skipped,
        k,
        order,
        workers,
    )

    pool = None
    if engine != "process" and total > 0:
        pool = open_engine(engine, scheduler=scheduler, workers=workers, shared_faces=shared_faces)
    elif workers > 1 and total > 0:
        # Forked workers (substituted functions in tests survive, no re-import) that die with
        # this process; no HDF5 file is open here while they start (module docstring).
        pool = WorkerPool(workers, initializer=_init_worker, initargs=(shared_faces,))
    # In-process path: the same global the pool initializer sets in workers, and the same
    # single-threaded BLAS, so results do not depend on the number of workers.
    previous_faces, _WORKER_FACES = _WORKER_FACES, shared_faces
    blas_limit = threadpoolctl.threadpool_limits(limits=1)
    chunk_size = int(chunk_size or 8 * getattr(pool, "n_workers", workers))
    # The remaining time is a moving average over items (spec2shape.data.progress), not
    # tqdm's per-update rate, which swings with the pool's bursts of results.
    eta = RemainingTime(total)
    bar = tqdm(
        total=total,
        disable=not progress,
        desc=f"spectra {path.name}",
        unit="mesh",
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}, {postfix}]",
        postfix="? left",
    )
    next_log = max(total // 10, 1)
    try:
        for group in groups:
            rows_all = todo[group.name]
            for start in range(0, len(rows_all), chunk_size):
                t_chunk = time.perf_counter()
                rows = rows_all[start : start + chunk_size]
                verts, faces = _read_chunk(path, group, rows)
                n = len(rows)
                args = (verts, faces, [k] * n, [order] * n, [normalize] * n, [boundary] * n)
                results = pool.map(_one, *args) if pool else map(_one, *args)
                values = np.full((n, k), np.nan)
                reasons = []
                for j, (ev, reason) in enumerate(results):
                    if ev is not None:
                        values[j] = ev
                    else:
                        log.warning(
                            "%s %s row %d: spectrum failed: %s", path, group.name, rows[j], reason
                        )
                        report.failures.setdefault(group.name, {})[int(rows[j])] = reason
                    reasons.append(reason)
                    bar.update()
                _write_chunk(path, group, rows, values, reasons)
                report.computed += sum(1 for r in reasons if not r)
                eta.update(n, time.perf_counter() - t_chunk)
                bar.set_postfix_str(str(eta))
                if eta.done >= next_log and eta.done < total:
                    log.info("%s: %d/%d spectra, %s", path.name, eta.done, total, eta)
                    next_log += max(total // 10, 1)
    except BaseException:
        if pool is not None:
            pool.terminate()  # do not wait for the tasks in flight
        raise
    finally:
        bar.close()
        blas_limit.restore_original_limits()
        _WORKER_FACES = previous_faces
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    report.seconds = time.perf_counter() - t0
    log.info(
        "%s: %d spectra computed in %.1f s, %d failed",
        path,
        report.computed,
        report.seconds,
        report.n_failed,
    )
    if report.n_failed and not allow_failures:
        first = [
            f"{g} row {i}: {r}" for g, rows in report.failures.items() for i, r in rows.items()
        ][:5]
        raise SpectraFailedError(
            f"{path}: {report.n_failed} spectra failed (stored as NaN, evals_done False, reasons "
            f"in 'evals_failure'); first: {'; '.join(first)}. Fix the meshes, or pass "
            f"--allow-failures (allow_failures=True) to accept a file with missing rows",
            report,
        )
    return report


def stored_failures(path: str | os.PathLike) -> dict[str, dict[int, str]]:
    """Failures recorded in a file: group name -> {row: reason} (empty groups omitted)."""
    with h5py.File(path, "r") as f:
        groups = [f, *f.get("variants", {}).values()]
        out = {g.name.lstrip("/") or "/": read_failures(g) for g in groups}
    return {name: rows for name, rows in out.items() if rows}
