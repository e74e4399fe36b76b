"""Reading dataset files: :func:`open_dataset` returns a validated, read-only
:class:`DatasetFile`; every error names the file, the field, what was expected and what was
found. Schema: ``docs/dataset_format.md``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from spec2shape.data.schema import FORMAT_NAME, LENGTH_UNITS, default_prepare_hint
from spec2shape.errors import InputError, MissingFileError

# Rows read per block when a whole array is scanned (NaN checks): bounds memory on big files.
_SCAN_BLOCK = 1 << 22

# A stored spectrum row must be λ1 ≤ … ≤ λK with λ1 ≥ 0, up to this round-off relative to the
# row's largest |λ| (compute_spectra clips round-off negatives to 0 and sorts, so its rows
# pass exactly; imported spectra get the tolerance).
EVALS_RTOL = 1e-8


def invalid_evals(values: np.ndarray) -> dict[str, np.ndarray]:
    """Rows of an (n, K) array that are not a spectrum λ1 ≤ … ≤ λK, λ1 ≥ 0.

    Returns
    -------
    dict
        ``"NaN/inf"``, ``"negative"`` and ``"unsorted"`` -> ascending row indices (int64;
        empty when none). A non-finite row is reported only as ``"NaN/inf"``.
    """
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    finite = np.isfinite(values).all(axis=1)
    safe = np.where(finite[:, None], values, 0.0)
    tol = EVALS_RTOL * np.abs(safe).max(axis=1, initial=0.0)[:, None]
    negative = finite & (safe < -tol).any(axis=1)
    unsorted = finite & (np.diff(safe, axis=1) < -tol).any(axis=1)
    return {
        "NaN/inf": np.flatnonzero(~finite),
        "negative": np.flatnonzero(negative),
        "unsorted": np.flatnonzero(unsorted),
    }


def describe_rows(rows: np.ndarray, limit: int = 10) -> str:
    """``[3, 17, 40, ...] (12 rows)`` for error messages."""
    shown = ", ".join(str(int(r)) for r in rows[:limit])
    return f"[{shown}{', ...' if len(rows) > limit else ''}] ({len(rows)} rows)"


def _decode(value):
    return value.decode() if isinstance(value, bytes) else value


@dataclass(frozen=True)
class ShapeGroup:
    """Location of one shape collection inside a file: the root (main shapes) or a variant.

    ``shared`` is True when one ``faces`` array serves every shape (root only).
    """

    name: str
    shared: bool
    n_shapes: int


class DatasetFile:
    """Validated read-only view of a dataset file (use :func:`open_dataset`).

    Use as a context manager or call :meth:`close`. Per-shape accessors read lazily;
    :meth:`load_vertices` and :meth:`evals_for` read whole arrays at once for training.
    """

    def __init__(self, path: str | os.PathLike, *, prepare_hint: str | None = None):
        self.path = Path(path)
        try:
            self._f = h5py.File(self.path, "r")
        except OSError as err:
            size = self.path.stat().st_size if self.path.exists() else 0
            detail = str(err).splitlines()[0] if str(err) else type(err).__name__
            hint = prepare_hint or default_prepare_hint(self.path)
            raise InputError(
                f"{self.path} ({size} bytes) cannot be read as an HDF5 dataset file ({detail}): "
                "it is truncated (an interrupted copy or download) or not an HDF5 file. Copy it "
                f"again, or delete it and re-create it: {hint}"
            ) from err
        try:
            self._validate()
        except BaseException:
            self._f.close()
            raise

    # -- context management ------------------------------------------------------------------
    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> DatasetFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"DatasetFile({str(self.path)!r}, n_shapes={self.n_shapes}, K={self.K}, "
            f"dim={self.dim}, shared_faces={self.shared_faces})"
        )

    # -- validation --------------------------------------------------------------------------
    def _error(self, field: str, message: str) -> ValueError:
        return InputError(f"{self.path}: field '{field}': {message}")

    def _require(self, group: h5py.Group, name: str, dtype, ndim: int) -> h5py.Dataset:
        field = f"{group.name.rstrip('/')}/{name}".lstrip("/")
        if name not in group:
            raise self._error(field, "missing (file incomplete or not written by write_dataset)")
        ds = group[name]
        if not isinstance(ds, h5py.Dataset):
            raise self._error(field, "expected a dataset, found a group")
        if ds.dtype != np.dtype(dtype):
            raise self._error(field, f"expected dtype {np.dtype(dtype)}, found {ds.dtype}")
        if ds.ndim != ndim:
            raise self._error(field, f"expected {ndim} dimensions, found shape {ds.shape}")
        return ds

    def _scan_finite(self, ds: h5py.Dataset, field: str) -> None:
        rows = max(1, _SCAN_BLOCK // max(1, int(np.prod(ds.shape[1:]))))
        for start in range(0, ds.shape[0], rows):
            block = ds[start : start + rows]
            bad = ~np.isfinite(block.reshape(len(block), -1)).all(axis=1)
            if bad.any():
                first = start + int(np.argmax(bad))
                raise self._error(
                    field,
                    f"NaN/inf values (first bad row {first}); re-create the file from its source",
                )

    def _validate_ragged(self, group: h5py.Group, n: int | None) -> int:
        prefix = group.name.rstrip("/").lstrip("/")
        field = f"{prefix}/" if prefix else ""
        verts = self._require(group, "vertices", np.float32, 2)
        faces = self._require(group, "faces", np.int32, 2)
        voff = self._require(group, "vertex_offsets", np.int64, 1)[()]
        foff = self._require(group, "face_offsets", np.int64, 1)[()]
        count = len(voff) - 1
        if n is not None and count != n:
            raise self._error(
                f"{field}vertex_offsets", f"expected {n + 1} entries, found {len(voff)}"
            )
        for name, off, total in (
            ("vertex_offsets", voff, verts.shape[0]),
            ("face_offsets", foff, faces.shape[0]),
        ):
            if len(off) != count + 1 or off[0] != 0 or off[-1] != total or (np.diff(off) < 0).any():
                raise self._error(
                    f"{field}{name}",
                    f"expected {count + 1} non-decreasing offsets "
                    f"from 0 to {total}, found {len(off)} entries ending at "
                    f"{off[-1] if len(off) else None}",
                )
        if faces.shape[1] != 3:
            raise self._error(f"{field}faces", f"expected (M, 3), found {faces.shape}")
        if verts.shape[1] not in (2, 3):
            raise self._error(f"{field}vertices", f"expected d in (2, 3), found {verts.shape}")
        all_faces = faces[()]
        owner = np.repeat(np.arange(count), np.diff(foff))
        limit = np.diff(voff)[owner][:, None]
        bad = (all_faces < 0) | (all_faces >= limit)
        if bad.any():
            shape = int(owner[np.nonzero(bad.any(axis=1))[0][0]])
            raise self._error(
                f"{field}faces",
                f"shape {shape} has vertex indices outside [0, {int(np.diff(voff)[shape])})",
            )
        self._scan_finite(verts, f"{field}vertices")
        return count

    def _validate_evals(self, group: h5py.Group, n: int) -> None:
        prefix = group.name.rstrip("/").lstrip("/")
        field = f"{prefix}/" if prefix else ""
        evals = self._require(group, "evals", np.float64, 2)
        done = self._require(group, "evals_done", np.bool_, 1)
        if evals.shape[0] != n or done.shape[0] != n:
            raise self._error(
                f"{field}evals",
                f"expected {n} rows (evals [N, K], evals_done "
                f"[N]), found {evals.shape} and {done.shape}",
            )
        if int(evals.attrs.get("K", -1)) != evals.shape[1]:
            raise self._error(
                f"{field}evals",
                f"attribute K={evals.attrs.get('K')} does not "
                f"match the {evals.shape[1]} stored columns",
            )

    def _validate(self) -> None:
        f = self._f
        if _decode(f.attrs.get("format")) != FORMAT_NAME:
            raise self._error(
                "/",
                f"root attribute format={_decode(f.attrs.get('format'))!r}, "
                f"expected {FORMAT_NAME!r}: not a spec2shape dataset file",
            )
        storage = _decode(f.attrs.get("storage"))
        if storage == "shared":
            verts = self._require(f, "vertices", np.float32, 3)
            faces = self._require(f, "faces", np.int32, 2)
            if verts.shape[2] not in (2, 3):
                raise self._error(
                    "vertices", f"expected (N, n, d) with d in (2, 3), found {verts.shape}"
                )
            if faces.shape[1] != 3:
                raise self._error("faces", f"expected (m, 3), found {faces.shape}")
            fv = faces[()]
            if fv.size and (fv.min() < 0 or fv.max() >= verts.shape[1]):
                raise self._error(
                    "faces",
                    f"vertex indices must lie in [0, {verts.shape[1]}), "
                    f"found range [{fv.min()}, {fv.max()}]",
                )
            self._scan_finite(verts, "vertices")
            n = verts.shape[0]
            self._dim = verts.shape[2]
        elif storage == "ragged":
            n = self._validate_ragged(f, None)
            self._dim = f["vertices"].shape[1]
        else:
            raise self._error(
                "/", f"root attribute storage={storage!r}, expected 'shared' or 'ragged'"
            )
        self._root = ShapeGroup("/", storage == "shared", n)
        self._length_unit = self._read_length_unit()
        self._validate_evals(f, n)
        if "split" in f:
            split = self._require(f, "split", np.uint8, 1)
            if split.shape != (n,):
                raise self._error("split", f"expected ({n},), found {split.shape}")
            names = json.loads(_decode(split.attrs.get("names", "[]")))
            codes = split[()]
            if codes.size and codes.max() >= len(names):
                raise self._error(
                    "split", f"code {codes.max()} has no entry in the names attribute {names}"
                )
            self._split_codes, self._split_names = codes, names
        else:
            self._split_codes, self._split_names = None, []
        for group_name in ("labels", "factors"):
            for name, ds in f.get(group_name, {}).items():
                if ds.shape[:1] != (n,):
                    raise self._error(
                        f"{group_name}/{name}",
                        f"expected first dimension {n}, found shape {ds.shape}",
                    )
        if "points" in f:
            pts = self._require(f, "points", np.float32, 3)
            if pts.shape[0] != n or pts.shape[2] != self._dim:
                raise self._error("points", f"expected ({n}, p, {self._dim}), found {pts.shape}")
            self._scan_finite(pts, "points")
            if "point_index" in f:
                idx = f["point_index"]
                if idx.shape not in ((pts.shape[1],), (n, pts.shape[1])):
                    raise self._error(
                        "point_index",
                        f"expected ({pts.shape[1]},) or ({n}, {pts.shape[1]}), found {idx.shape}",
                    )
        self._variants = {}
        for name, group in f.get("variants", {}).items():
            nv = self._validate_ragged(group, None)
            self._validate_evals(group, nv)
            src = self._require(group, "source_index", np.int64, 1)[()]
            if src.shape != (nv,) or (src.size and (src.min() < 0 or src.max() >= n)):
                raise self._error(
                    f"variants/{name}/source_index",
                    f"expected {nv} indices in [0, {n}), found shape {src.shape}",
                )
            self._variants[name] = ShapeGroup(f"variants/{name}", False, nv)

    # -- metadata ----------------------------------------------------------------------------
    @property
    def n_shapes(self) -> int:
        return self._root.n_shapes

    @property
    def K(self) -> int:
        return int(self._f["evals"].shape[1])

    @property
    def dim(self) -> int:
        return int(self._dim)

    @property
    def shared_faces(self) -> bool:
        return self._root.shared

    @property
    def attrs(self) -> dict[str, Any]:
        """Provenance attributes; ``parameters`` decoded from JSON."""
        out = {key: _decode(value) for key, value in self._f.attrs.items()}
        if isinstance(out.get("parameters"), str):
            out["parameters"] = json.loads(out["parameters"] or "{}")
        return out

    def _read_length_unit(self) -> str | None:
        # "units" is the name ICT-FaceKit files used before the format named the attribute.
        for key in ("length_unit", "units"):
            if key in self._f.attrs:
                unit = _decode(self._f.attrs[key])
                if unit not in LENGTH_UNITS:
                    raise self._error(
                        f"/@{key}",
                        f"unknown length unit {unit!r}, expected one of {sorted(LENGTH_UNITS)}; "
                        "fix it with h5py (f.attrs['length_unit'] = 'm') or re-create the file",
                    )
                return unit
        return None

    @property
    def length_unit(self) -> str | None:
        """Declared length unit of the shapes (``"m"``, ``"cm"``, ...; eigenvalues are in
        1/unit²), or None for files written before the attribute existed (callers then
        assume the objective's unit, see ``SpectralDataModule.length_unit``)."""
        return self._length_unit

    @property
    def evals_attrs(self) -> dict[str, Any]:
        """Attributes of ``evals``: discretisation, order, boundary, normalize, K, ..."""
        return {key: _decode(value) for key, value in self._f["evals"].attrs.items()}

    # -- shapes ------------------------------------------------------------------------------
    def _group(self, group: ShapeGroup) -> h5py.Group:
        return self._f if group.name == "/" else self._f[group.name]

    def _ragged_item(self, group: ShapeGroup, name: str, i: int) -> np.ndarray:
        g = self._group(group)
        off = g["vertex_offsets" if name == "vertices" else "face_offsets"]
        if not -group.n_shapes <= i < group.n_shapes:
            raise IndexError(f"{self.path}: shape {i} out of range (N={group.n_shapes})")
        i %= group.n_shapes
        return g[name][off[i] : off[i + 1]]

    def vertices(self, i: int) -> np.ndarray:
        """Vertices of shape ``i``, (n_i, d) float32."""
        if self.shared_faces:
            return self._f["vertices"][i]
        return self._ragged_item(self._root, "vertices", i)

    def faces(self, i: int | None = None) -> np.ndarray:
        """Faces of shape ``i`` (any ``i`` or None when shared), (m, 3) int32."""
        if self.shared_faces:
            return self._f["faces"][()]
        if i is None:
            raise InputError(f"{self.path}: ragged storage, faces(i) needs a shape index")
        return self._ragged_item(self._root, "faces", i)

    def load_vertices(self) -> np.ndarray | list[np.ndarray]:
        """All vertices in one read: (N, n, d) float32 (shared) or list of (n_i, d) float32."""
        if self.shared_faces:
            return self._f["vertices"][()]
        return _split_rows(self._f["vertices"][()], self._f["vertex_offsets"][()])

    def load_faces(self) -> np.ndarray | list[np.ndarray]:
        """All faces: (m, 3) int32 (shared) or list of N (m_i, 3) int32."""
        if self.shared_faces:
            return self._f["faces"][()]
        return _split_rows(self._f["faces"][()], self._f["face_offsets"][()])

    # -- spectra -----------------------------------------------------------------------------
    @property
    def evals_done(self) -> np.ndarray:
        """(N,) bool: rows of ``evals`` that are computed."""
        return self._f["evals_done"][()]

    @property
    def spectra_complete(self) -> bool:
        """True when every row of the main shapes and of every variant is computed."""
        return all(bool(self._group(g)["evals_done"][()].all()) for g in self.shape_groups())

    @property
    def evals(self) -> np.ndarray:
        """(N, K) float64 λ1..λK of every shape (raises if any row is not computed)."""
        return self.evals_for(self.K)

    def evals_for(self, k: int) -> np.ndarray:
        """First ``k`` eigenvalues λ1..λk of every shape, (N, k) float64.

        Raises
        ------
        ValueError
            If ``k`` exceeds the stored K or some rows are not computed (or failed).
        """
        return self._evals(self._root, k)

    def _evals(self, group: ShapeGroup, k: int) -> np.ndarray:
        g = self._group(group)
        where = f"{self.path}" + ("" if group.name == "/" else f" ({group.name})")
        K = int(g["evals"].shape[1])
        if not 1 <= k <= K:
            raise InputError(
                f"dataset {where} stores K={K} eigenvalues, k={k} requested; re-run "
                f"`python data_prep/compute_spectra.py {self.path} --k {k} --overwrite-evals`"
                if k > K
                else f"k must be >= 1, got {k}"
            )
        done = g["evals_done"][()]
        if not done.all():
            missing = np.nonzero(~done)[0]
            raise InputError(
                f"dataset {where}: evals not computed for {len(missing)} of {len(done)} shapes "
                f"(first rows {missing[:10].tolist()}); run "
                f"`python data_prep/compute_spectra.py {self.path}`"
            )
        values = g["evals"][()]
        bad = {what: rows for what, rows in invalid_evals(values).items() if rows.size}
        if bad:
            field = f"{group.name.strip('/')}/evals".lstrip("/")
            listed = "; ".join(
                f"{what} in rows {describe_rows(rows)}" for what, rows in bad.items()
            )
            raise InputError(
                f"{self.path}: field '{field}': rows flagged done hold values that are not "
                f"eigenvalues 0 ≤ λ1 ≤ … ≤ λK: {listed}. Recompute exactly those rows with "
                f"`python data_prep/compute_spectra.py {self.path} --recompute-invalid`"
            )
        return values[:, :k]

    @property
    def failures(self) -> dict[int, str]:
        """Main shapes whose spectrum failed in the last compute_spectra run: row -> reason.

        Read from the optional ``evals_failure`` [N] str dataset ("" = no failure).
        """
        return read_failures(self._f)

    # -- splits, labels, points --------------------------------------------------------------
    @property
    def split_names(self) -> list[str]:
        """Names of the non-empty splits stored in the file."""
        if self._split_codes is None:
            return []
        present = set(np.unique(self._split_codes).tolist())
        return [name for i, name in enumerate(self._split_names) if i in present]

    def split_indices(self, name: str) -> np.ndarray:
        """Rows of split ``name`` ("train", "val", "test", ...), ascending (n_split,) int64."""
        if self._split_codes is None:
            raise InputError(
                f"{self.path}: field 'split': missing; the file stores no train/val/test assignment"
            )
        if name not in self.split_names:
            raise InputError(
                f"{self.path}: field 'split': no {name!r} split; the file has {self.split_names}"
            )
        return np.nonzero(self._split_codes == self._split_names.index(name))[0].astype(np.int64)

    @property
    def labels(self) -> dict[str, np.ndarray]:
        """``labels/*``: name -> (N,) int64 or str (object) array."""
        return {name: _read_labels(ds) for name, ds in self._f.get("labels", {}).items()}

    @property
    def factors(self) -> dict[str, np.ndarray]:
        """``factors/*``: name -> (N, ...) float64 array."""
        return {name: ds[()] for name, ds in self._f.get("factors", {}).items()}

    @property
    def points(self) -> np.ndarray | None:
        """(N, p, d) float32 point clouds, or None."""
        return self._f["points"][()] if "points" in self._f else None

    @property
    def point_index(self) -> np.ndarray | None:
        """(p,) or (N, p) int64 vertex indices of ``points``, or None."""
        return self._f["point_index"][()] if "point_index" in self._f else None

    # -- variants ----------------------------------------------------------------------------
    @property
    def variant_names(self) -> list[str]:
        return list(self._variants)

    def variant(self, name: str, k: int | None = None) -> Variant:
        """Load variant ``name`` with its first ``k`` eigenvalues (all K when None)."""
        evals, source_index = self.variant_evals(name, k)
        g = self._group(self._variants[name])
        return Variant(
            name=name,
            vertices=_split_rows(g["vertices"][()], g["vertex_offsets"][()]),
            faces=_split_rows(g["faces"][()], g["face_offsets"][()]),
            evals=evals,
            source_index=source_index,
        )

    def variant_evals(self, name: str, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Variant ``name``'s first ``k`` eigenvalues (Nv, k) float64 and ``source_index``
        (Nv,) int64, without reading its geometry."""
        if name not in self._variants:
            raise InputError(
                f"{self.path}: field 'variants/{name}': missing; the file has "
                f"variants {self.variant_names}"
            )
        group = self._variants[name]
        g = self._group(group)
        evals = self._evals(group, int(g["evals"].shape[1]) if k is None else k)
        return evals, g["source_index"][()]

    def shape_groups(self) -> list[ShapeGroup]:
        """The main shapes followed by every variant (what compute_spectra fills)."""
        return [self._root, *self._variants.values()]


@dataclass
class Variant:
    """A resolution/remeshing variant: ``vertices``/``faces`` lists of (n_i, d) float32 /
    (m_i, 3) int32, ``evals`` (Nv, k) float64, ``source_index`` (Nv,) int64 rows of the main
    shapes they were derived from."""

    name: str
    vertices: list[np.ndarray] = dataclasses.field(repr=False)
    faces: list[np.ndarray] = dataclasses.field(repr=False)
    evals: np.ndarray = dataclasses.field(repr=False)
    source_index: np.ndarray = dataclasses.field(repr=False)

    def __len__(self) -> int:
        return len(self.vertices)


def read_failures(group: h5py.Group) -> dict[int, str]:
    """Rows with a non-empty ``evals_failure`` entry in ``group``: row -> reason."""
    if "evals_failure" not in group:
        return {}
    reasons = group["evals_failure"].asstr()[()]
    return {int(i): str(reasons[i]) for i in np.nonzero(reasons != "")[0]}


def _split_rows(values: np.ndarray, offsets: np.ndarray) -> list[np.ndarray]:
    return [values[offsets[i] : offsets[i + 1]] for i in range(len(offsets) - 1)]


def _read_labels(ds: h5py.Dataset) -> np.ndarray:
    if h5py.check_string_dtype(ds.dtype) is not None:
        return ds.asstr()[()].astype(object)
    return ds[()]


def open_dataset(path: str | os.PathLike, *, prepare_hint: str | None = None) -> DatasetFile:
    """Open and validate a dataset file.

    Parameters
    ----------
    path : path-like
        The ``.h5`` file.
    prepare_hint : str, optional
        The command that creates the file, quoted when it is missing.

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message says how to create it).
    ValueError
        If the file is not readable HDF5 (truncated copy), a field is missing or has the
        wrong shape/dtype, or vertices hold NaN/inf.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(
            f"dataset file {path} does not exist; {prepare_hint or default_prepare_hint(path)}"
        )
    return DatasetFile(path, prepare_hint=prepare_hint)
