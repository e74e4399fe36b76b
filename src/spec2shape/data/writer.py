"""Writing dataset files: :func:`write_dataset` validates every field and creates the file
atomically (a temporary file in the same directory, then :func:`os.replace`), so a crash
never leaves a partial file under the final name. Schema: ``docs/dataset_format.md``.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from spec2shape.data.schema import (
    FORMAT_NAME,
    FORMAT_VERSION,
    SPLIT_NAMES,
    length_unit_metres,
    spec2shape_version,
)
from spec2shape.errors import InputError

log = logging.getLogger(__name__)


def _as_float32_shapes(vertices, field: str) -> tuple[np.ndarray | list[np.ndarray], bool]:
    """Return (array (N, n, d) float32, True) or (list of (n_i, d) float32, False)."""
    if isinstance(vertices, np.ndarray) and vertices.dtype != object:
        if vertices.ndim != 3:
            raise InputError(
                f"{field}: expected an (N, n, d) array (shared faces) or a list of (n_i, d) "
                f"arrays (ragged), found shape {vertices.shape}"
            )
        return np.ascontiguousarray(vertices, dtype=np.float32), True
    shapes = [np.asarray(v, dtype=np.float32) for v in vertices]
    for i, v in enumerate(shapes):
        if v.ndim != 2:
            raise InputError(f"{field}[{i}]: expected (n_i, d), found shape {v.shape}")
    return shapes, False


def _check_faces(faces: np.ndarray, n_vertices: int, field: str) -> np.ndarray:
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{field}: expected (m, 3) triangle indices, found shape {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError(f"{field}: expected integer indices, found dtype {faces.dtype}")
    if faces.size and (faces.min() < 0 or faces.max() >= n_vertices):
        bad = np.unique(np.nonzero((faces < 0) | (faces >= n_vertices))[0])
        raise InputError(
            f"{field}: vertex indices must lie in [0, {n_vertices}), faces {bad[:10].tolist()} "
            f"are out of range"
        )
    return faces.astype(np.int32)


def _check_finite(array: np.ndarray, field: str) -> None:
    bad = ~np.isfinite(array)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        raise InputError(f"{field}: NaN/inf values in rows {rows[:10].tolist()} ({len(rows)} rows)")


def _write_ragged(
    group: h5py.Group, vertices: list[np.ndarray], faces: list[np.ndarray], field: str
) -> None:
    if len(faces) != len(vertices):
        raise InputError(
            f"{field}: {len(vertices)} vertex arrays but {len(faces)} face arrays; ragged storage "
            f"needs one faces array per shape"
        )
    dims = {v.shape[1] for v in vertices}
    if len(dims) > 1:
        raise InputError(f"{field}: shapes mix dimensions {sorted(dims)}; one d per file")
    checked = [
        _check_faces(f, len(v), f"{field}.faces[{i}]")
        for i, (v, f) in enumerate(zip(vertices, faces, strict=True))
    ]
    for i, v in enumerate(vertices):
        _check_finite(v, f"{field}.vertices[{i}]")
    d = dims.pop() if dims else 3
    group.create_dataset(
        "vertices", data=np.concatenate(vertices) if vertices else np.zeros((0, d), np.float32)
    )
    group.create_dataset(
        "vertex_offsets",
        data=np.concatenate([[0], np.cumsum([len(v) for v in vertices])]).astype(np.int64),
    )
    group.create_dataset(
        "faces", data=np.concatenate(checked) if checked else np.zeros((0, 3), np.int32)
    )
    group.create_dataset(
        "face_offsets",
        data=np.concatenate([[0], np.cumsum([len(f) for f in checked])]).astype(np.int64),
    )


def _write_evals(
    group: h5py.Group, n: int, K: int, evals: np.ndarray | None, meta: Mapping[str, Any] | None
) -> None:
    """Create ``evals`` [n, K] (NaN where not computed) and ``evals_done`` [n]."""
    if evals is None:
        values = np.full((n, K), np.nan)
    else:
        values = np.asarray(evals, dtype=np.float64)
        if values.shape != (n, K):
            raise InputError(f"{group.name}/evals: expected shape {(n, K)}, found {values.shape}")
    done = np.isfinite(values).all(axis=1)
    ds = group.create_dataset("evals", data=values)
    group.create_dataset("evals_done", data=done)
    meta = dict(meta or {})
    ds.attrs["discretisation"] = meta.pop("discretisation", "fem")
    # order 0 = "nothing computed yet"; compute_spectra sets it when it writes the first row.
    ds.attrs["order"] = int(meta.pop("order", 0 if evals is None else -1))
    ds.attrs["boundary"] = meta.pop("boundary", "neumann")
    ds.attrs["normalize"] = meta.pop("normalize", "none")
    ds.attrs["K"] = K
    ds.attrs["spec2shape_version"] = spec2shape_version()
    for key, value in meta.items():
        ds.attrs[key] = value


def _split_codes(split, n: int) -> tuple[np.ndarray, list[str]]:
    """Split given as N names or as {name: indices} → (uint8 codes [N], names)."""
    if isinstance(split, Mapping):
        names = list(SPLIT_NAMES) + sorted(set(split) - set(SPLIT_NAMES))
        codes = np.full(n, 255, dtype=np.uint8)
        for name, idx in split.items():
            idx = np.asarray(idx, dtype=np.int64)
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise InputError(f"split[{name!r}]: indices must lie in [0, {n})")
            if (codes[idx] != 255).any():
                raise InputError(f"split[{name!r}]: some shapes are already in another split")
            codes[idx] = names.index(name)
        if (codes == 255).any():
            missing = np.nonzero(codes == 255)[0]
            raise InputError(
                f"split: shapes {missing[:10].tolist()} ({len(missing)}) belong to no split"
            )
        return codes, names
    labels = np.asarray(split).astype(str)
    if labels.shape != (n,):
        raise InputError(f"split: expected {n} split names, found shape {labels.shape}")
    names = list(SPLIT_NAMES) + sorted(set(labels.tolist()) - set(SPLIT_NAMES))
    lookup = {name: i for i, name in enumerate(names)}
    return np.array([lookup[s] for s in labels], dtype=np.uint8), names


def _write_per_shape(group: h5py.Group, name: str, values, n: int, field: str) -> None:
    array = np.asarray(values)
    if array.shape[:1] != (n,):
        raise InputError(f"{field}: expected first dimension N={n}, found shape {array.shape}")
    if array.dtype.kind in "USO":
        group.create_dataset(name, data=array.astype(str).astype(object), dtype=h5py.string_dtype())
    elif array.dtype.kind in "iub":
        group.create_dataset(name, data=array.astype(np.int64))
    else:
        group.create_dataset(name, data=array.astype(np.float64))


def _provenance(attrs: Mapping[str, Any] | None) -> dict[str, Any]:
    out = {"source": "", "generator": "", "parameters": "{}", "seed": -1}
    for key, value in (attrs or {}).items():
        if key == "parameters" and not isinstance(value, str):
            value = json.dumps(value, sort_keys=True, default=str)
        elif value is None:
            value = ""
        elif key == "length_unit":
            length_unit_metres(value, "attrs['length_unit']")
        out[key] = value
    out.setdefault("created", datetime.now(timezone.utc).isoformat(timespec="seconds"))
    out["format"] = FORMAT_NAME
    out["format_version"] = FORMAT_VERSION
    out["spec2shape_version"] = spec2shape_version()
    return out


def write_dataset(
    path: str | os.PathLike,
    *,
    vertices,
    faces,
    K: int,
    split=None,
    labels: Mapping[str, Any] | None = None,
    factors: Mapping[str, Any] | None = None,
    points: np.ndarray | None = None,
    point_index: np.ndarray | None = None,
    variants: Mapping[str, Mapping[str, Any]] | None = None,
    attrs: Mapping[str, Any] | None = None,
    overwrite: bool = False,
    evals: np.ndarray | None = None,
    evals_meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write a new dataset file atomically.

    Parameters
    ----------
    path : path-like
        Destination ``.h5`` file. Written to ``<path>.tmp-<pid>`` first, then renamed, so a
        crash never leaves a partial file under ``path``.
    vertices : (N, n, d) array or list of N (n_i, d) arrays
        Shapes (length units of the source). An array means shared connectivity (``faces`` is
        one (m, 3) array); a list means ragged storage (``faces`` is a list of N arrays).
    faces : (m, 3) int array or list of N (m_i, 3) int arrays
        Triangles, 0-based indices into the shape's own vertices.
    K : int
        Number of eigenvalues λ1..λK the file will hold; ``evals`` is created as NaN with
        ``evals_done`` False unless ``evals`` is given.
    split : sequence of N str or mapping name -> indices, optional
        Train/val/test assignment, stored as uint8 codes with the name list in the
        ``names`` attribute.
    labels : mapping name -> (N,) int or str array, optional
        E.g. ``identity``, ``expression``, ``class`` (stored under ``labels/``).
    factors : mapping name -> (N, ...) float array, optional
        Generative factors of synthetic data (stored under ``factors/``).
    points : (N, p, d) float array, optional
        Point clouds. ``point_index`` ((p,) or (N, p) int) records which vertices they are
        when sampled from the vertices.
    variants : mapping name -> {"vertices": list, "faces": list, "source_index": (Nv,) int}
        Re-meshed versions of some shapes (e.g. ``"res1000"``), always ragged; an optional
        ``"evals"`` (Nv, K) entry stores precomputed spectra.
    attrs : mapping, optional
        Provenance: ``source``, ``generator``, ``parameters`` (dict, stored as JSON), ``seed``,
        ``length_unit`` (the shapes' unit, one of ``schema.LENGTH_UNITS``: "m", "cm", ...;
        every source should record it) and anything else scalar; ``created`` defaults to
        now (UTC).
    overwrite : bool
        Replace an existing file (otherwise :class:`FileExistsError`).
    evals : (N, K) float array, optional
        Precomputed spectra (e.g. imported from the authors' releases); rows with NaN are left
        undone. ``evals_meta`` then states ``order``, ``normalize`` and the like.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    if int(K) < 1:
        raise InputError(f"K: need at least one eigenvalue, found K={K}")
    K = int(K)
    shapes, shared = _as_float32_shapes(vertices, "vertices")
    n_shapes = len(shapes)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(_provenance(attrs))
            if shared:
                _check_finite(shapes.reshape(n_shapes, -1), "vertices")
                f.create_dataset("vertices", data=shapes, chunks=True)
                f.create_dataset("faces", data=_check_faces(faces, shapes.shape[1], "faces"))
                f.attrs["storage"] = "shared"
            else:
                if isinstance(faces, np.ndarray) and faces.dtype != object and faces.ndim == 2:
                    raise InputError(
                        "faces: ragged vertices (a list) need a list of per-shape faces arrays"
                    )
                _write_ragged(f, shapes, list(faces), "vertices")
                f.attrs["storage"] = "ragged"
            _write_evals(f, n_shapes, K, evals, evals_meta)
            if split is not None:
                codes, names = _split_codes(split, n_shapes)
                f.create_dataset("split", data=codes).attrs["names"] = json.dumps(names)
            for group_name, entries in (("labels", labels), ("factors", factors)):
                if entries:
                    group = f.create_group(group_name)
                    for name, values in entries.items():
                        _write_per_shape(group, name, values, n_shapes, f"{group_name}/{name}")
            if points is not None:
                _write_points(f, points, point_index, n_shapes, shapes, shared)
            for name, variant in (variants or {}).items():
                _write_variant(f, name, variant, n_shapes, K, evals_meta)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    log.info(
        "wrote %s (%d shapes, %s storage, K=%d)",
        path,
        n_shapes,
        "shared" if shared else "ragged",
        K,
    )
    return path


def _write_points(f, points, point_index, n_shapes, shapes, shared) -> None:
    points = np.asarray(points, dtype=np.float32)
    d = shapes.shape[2] if shared else (shapes[0].shape[1] if shapes else 3)
    if points.ndim != 3 or points.shape[0] != n_shapes or points.shape[2] != d:
        raise InputError(f"points: expected (N={n_shapes}, p, d={d}), found {points.shape}")
    _check_finite(points.reshape(n_shapes, -1), "points")
    f.create_dataset("points", data=points, chunks=True)
    if point_index is not None:
        index = np.asarray(point_index)
        p = points.shape[1]
        if index.shape not in ((p,), (n_shapes, p)):
            raise InputError(
                f"point_index: expected ({p},) or ({n_shapes}, {p}), found {index.shape}"
            )
        f.create_dataset("point_index", data=index.astype(np.int64))


def _write_variant(f, name, variant, n_shapes, K, evals_meta) -> None:
    field = f"variants/{name}"
    missing = {"vertices", "faces", "source_index"} - set(variant)
    if missing:
        raise InputError(f"{field}: missing entries {sorted(missing)}")
    group = f.require_group("variants").create_group(name)
    vertices = [np.asarray(v, dtype=np.float32) for v in variant["vertices"]]
    _write_ragged(group, vertices, list(variant["faces"]), field)
    source = np.asarray(variant["source_index"], dtype=np.int64)
    if source.shape != (len(vertices),):
        raise InputError(f"{field}/source_index: expected ({len(vertices)},), found {source.shape}")
    if source.size and (source.min() < 0 or source.max() >= n_shapes):
        raise InputError(f"{field}/source_index: indices must lie in [0, {n_shapes})")
    group.create_dataset("source_index", data=source)
    _write_evals(group, len(vertices), K, variant.get("evals"), evals_meta)
