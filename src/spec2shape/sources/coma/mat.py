"""COMA faces: import of the authors' preprocessed MATLAB v7.3 release (Marin et al.).

Marin et al. shipped preprocessed MATLAB v7.3 files (HDF5 containers; MATLAB stores arrays
column-major, so h5py sees every axis order reversed):

* ``coma_FEM.mat``: ``meshes_noeye`` [N, 3931, 3] (all 20,465 COMA frames, noeye) and
  ``noeye_evals_FEM3`` [N, ≥31] cubic-FEM eigenvalues whose column 0 is λ0 ≈ 0 (dropped).
  No faces: they come from a FLAME/COMA mesh (``faces_from``) or a faces variable.
* ``remeshed_{200,500,1000}.mat``: ``all_evals_FEM3`` [Nr, ≥31] (column 0 = λ0) of the first
  Nr (100 in the authors' evaluation) test-subject shapes, each remeshed to about 200 / 500 /
  1000 vertices. The evaluation script uses only these eigenvalues; remeshed vertices and
  faces, if a file holds them (numeric [Nr, n, 3] + shared faces, or cell arrays of
  per-shape arrays; variable names in :data:`REMESHED_VERTEX_VARS` /
  :data:`REMESHED_FACE_VARS`), are imported too.
* ``PI_coma.mat``: ``PI``, 1-based indices of the vertex subset used as point clouds.

The authors' scripts index rows of ``coma_FEM.mat`` as follows (1-based, see
:data:`AUTHORS_PROTOCOL`): test subject = rows 18531..N, three outlier rows excluded,
ten rows reserved for remeshing figures excluded from training, training = every 10th
row (rows 1, 11, 21, ...) outside those sets. :func:`import_coma_mat` reproduces this.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import h5py
import numpy as np

from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.checks import validate_mesh
from spec2shape.geometry.io import load_mesh
from spec2shape.sources.coma.raw import FLAME_NOEYE_N_VERTICES, coma_split, noeye_vertices
from spec2shape.sources.common import PrepOptions, build_or_resume

__all__ = [
    "AUTHORS_PROTOCOL",
    "read_mat_variables",
    "read_mat_names",
    "load_coma_fem_mat",
    "load_remeshed_mat",
    "load_point_index_mat",
    "authors_split",
    "import_coma_mat",
]

log = logging.getLogger(__name__)

COMA_MAT_LAYOUT = (
    "<mat_dir>/coma_FEM.mat (meshes_noeye, noeye_evals_FEM3), optional "
    "<mat_dir>/remeshed_{200,500,1000}.mat (all_evals_FEM3) and <mat_dir>/PI_coma.mat (PI), "
    "from the authors' data.zip (github.com/riccardomarin/InstantRecoveryFromSpectrum, "
    "data/download_data.py)"
)


# Row conventions of the authors' coma_FEM.mat, 1-based as in their scripts.
AUTHORS_PROTOCOL: dict[str, object] = {
    "test_start_row": 18531,
    "outlier_rows": (6710, 6792, 6980),
    "remeshed_rows": (820, 1200, 7190, 11700, 12500, 14270, 15000, 16300, 19180, 20000),
    "datastep": 10,
}

# K=None keeps the release's own cubic eigenvalues (import_coma_mat).
MAT_OPTIONS = PrepOptions(K=None)
REMESHED_VERTEX_VARS = ("meshes", "all_meshes", "meshes_remeshed", "vertices", "VERT", "X")
REMESHED_FACE_VARS = ("faces", "all_faces", "TRIV", "F", "f", "tri")
FEM_FACE_VARS = ("faces", "f", "TRIV", "F", "tri")
# A λ0 column entry counts as zero when below this fraction of the same row's λ1.
_LAMBDA0_REL_TOL = 1e-3
# Largest edge of a correctly indexed face relative to the bounding-box diagonal; faces read
# with the wrong vertex order produce edges across the whole face.
_MAX_EDGE_FRACTION = 0.25


def _h5_value(f: h5py.File, ds: h5py.Dataset) -> tuple[object, bool]:
    """(value, written_by_matlab) of a v7.3 variable; cell arrays become lists of arrays."""
    matlab = "MATLAB_class" in ds.attrs
    cls = ds.attrs.get("MATLAB_class", b"")
    cls = cls.decode() if isinstance(cls, bytes) else str(cls)
    if cls == "cell" or h5py.check_dtype(ref=ds.dtype) is not None:
        # Stored axis order is MATLAB's reversed, so C order over the stored array is
        # MATLAB's column-major linear order.
        return [f[ref][()] for ref in ds[()].ravel()], matlab
    return ds[()], matlab


def read_mat_variables(
    path: str | Path, names: Sequence[str], *, required: Sequence[str] = ()
) -> dict[str, tuple[object, bool]]:
    """Read variables from a ``.mat`` file (v7.3/HDF5 via h5py, older versions via scipy).

    Parameters
    ----------
    path : path-like
    names : sequence of str
        Variables wanted; absent ones are left out of the result.
    required : sequence of str
        Variables whose absence is an error.

    Returns
    -------
    dict name -> (value, matlab_order)
        ``value`` is the raw array (or list of arrays for a cell array). ``matlab_order`` is
        True when the array's axes are stored reversed (an HDF5 dataset written by MATLAB
        or a MATLAB-compatible writer, i.e. with a ``MATLAB_class`` attribute); False when
        the array is already in MATLAB's axis order (scipy-read, or plain h5py output).
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{path} does not exist; expected {COMA_MAT_LAYOUT}")
    out: dict[str, tuple[object, bool]] = {}
    if h5py.is_hdf5(path):
        with h5py.File(path, "r") as f:
            for name in names:
                if name in f and isinstance(f[name], h5py.Dataset):
                    out[name] = _h5_value(f, f[name])
    else:
        import scipy.io

        try:
            data = scipy.io.loadmat(path, variable_names=list(names))
        except Exception as err:  # scipy raises several types for non-MAT input
            raise InputError(f"{path}: not a readable MATLAB file ({err})") from err
        for name in names:
            if name in data:
                value = data[name]
                if value.dtype == object:
                    value = [np.asarray(v) for v in value.ravel(order="F")]
                out[name] = (value, False)
    missing = [n for n in required if n not in out]
    if missing:
        found = sorted(read_mat_names(path))
        raise InputError(
            f"{path}: variables {missing} missing (found {found}); expected {COMA_MAT_LAYOUT}"
        )
    return out


def read_mat_names(path: str | Path) -> list[str]:
    """Names of the top-level variables of a ``.mat`` file."""
    if h5py.is_hdf5(path):
        with h5py.File(path, "r") as f:
            return [k for k in f if not k.startswith("#")]
    import scipy.io

    return [entry[0] for entry in scipy.io.whosmat(path)]


def _orient(
    value: np.ndarray, matlab_order: bool, ok: Callable[[tuple], bool], what: str, expected: str
) -> np.ndarray:
    """Return ``value`` in MATLAB axis order, checked against the known dimension sizes.

    The stored orientation is tried first (reversed when written by MATLAB); if its shape
    contradicts what is known, the other orientation is tried.
    """
    value = np.asarray(value)
    first, second = (value.T, value) if matlab_order else (value, value.T)
    for candidate in (first, second):
        if ok(candidate.shape):
            if candidate is second:
                log.info(
                    "%s: stored as %s, read transposed to %s", what, value.shape, candidate.shape
                )
            return candidate
    raise InputError(f"{what}: found shape {value.shape} (either axis order), expected {expected}")


def _drop_lambda0(evals: np.ndarray, what: str) -> np.ndarray:
    """Columns 1.. of an eigenvalue table whose column 0 must be the constant mode λ0 ≈ 0."""
    evals = np.asarray(evals, dtype=np.float64)
    if evals.shape[1] < 2:
        raise InputError(f"{what}: need λ0 plus at least one eigenvalue, found {evals.shape}")
    if not np.isfinite(evals).all():
        raise InputError(
            f"{what}: NaN/inf eigenvalues in rows "
            f"{np.flatnonzero(~np.isfinite(evals).all(1))[:10].tolist()}"
        )
    bad = np.flatnonzero(np.abs(evals[:, 0]) > _LAMBDA0_REL_TOL * np.abs(evals[:, 1]))
    if bad.size:
        raise InputError(
            f"{what}: column 0 should be λ0 ≈ 0 (dropped), but rows {bad[:10].tolist()} have "
            f"λ0/λ1 above {_LAMBDA0_REL_TOL} (first: {evals[bad[0], :2].tolist()}); the table "
            "does not hold λ0 in column 0"
        )
    out = evals[:, 1:]
    if (np.diff(out, axis=1) < 0).any():
        raise InputError(f"{what}: eigenvalues are not ascending along each row")
    return out


def load_coma_fem_mat(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read the authors' ``coma_FEM.mat``.

    Returns
    -------
    meshes : ndarray, float32, shape (N, n, 3)
        ``meshes_noeye`` (n = 3,931 for the release).
    evals : ndarray, float64, shape (N, K)
        ``noeye_evals_FEM3`` without column 0 (λ0): λ1..λK, K ≥ 30.
    faces : ndarray, int64, shape (m, 3) or None
        0-based faces if the file holds a faces variable (:data:`FEM_FACE_VARS`), else None.
    """
    data = read_mat_variables(
        path,
        ["meshes_noeye", "noeye_evals_FEM3", *FEM_FACE_VARS],
        required=["meshes_noeye", "noeye_evals_FEM3"],
    )
    meshes = _orient(
        *data["meshes_noeye"],
        lambda s: len(s) == 3 and s[2] == 3,
        f"{path}: meshes_noeye",
        "[N, n, 3]",
    )
    n_shapes, n = meshes.shape[:2]
    if n != FLAME_NOEYE_N_VERTICES:
        log.warning(
            "%s: meshes_noeye has %d vertices per shape (the release has %d)",
            path,
            n,
            FLAME_NOEYE_N_VERTICES,
        )
    raw = _orient(
        *data["noeye_evals_FEM3"],
        lambda s: len(s) == 2 and s[0] == n_shapes,
        f"{path}: noeye_evals_FEM3",
        f"[N={n_shapes}, >=2]",
    )
    evals = _drop_lambda0(raw, f"{path}: noeye_evals_FEM3")
    faces = None
    for name in FEM_FACE_VARS:
        if name in data:
            faces = _matlab_faces(data[name], n, f"{path}: {name}")
            break
    return meshes.astype(np.float32), evals, faces


def _matlab_faces(entry: tuple[object, bool], n_vertices: int, what: str) -> np.ndarray:
    """1-based MATLAB triangle indices → 0-based int64 (m, 3)."""
    faces = _orient(*entry, lambda s: len(s) == 2 and s[1] == 3, what, "[m, 3]")
    return _one_based(faces, n_vertices, what).reshape(-1, 3)


def _one_based(values, n: int, what: str) -> np.ndarray:
    """1-based integer-valued array with entries in [1, n] → 0-based int64."""
    values = np.asarray(values)
    if values.size == 0 or not np.all(np.equal(np.mod(values, 1), 0)):
        raise InputError(f"{what}: expected non-empty integer-valued 1-based indices")
    values = values.astype(np.int64)
    if values.min() < 1 or values.max() > n:
        raise InputError(
            f"{what}: 1-based indices must lie in [1, {n}], found range [{values.min()}, "
            f"{values.max()}]"
        )
    return values - 1


def load_remeshed_mat(path: str | Path, n_rows_max: int | None = None) -> dict:
    """Read a ``remeshed_<res>.mat`` file.

    Parameters
    ----------
    path : path-like
    n_rows_max : int, optional
        Number of test shapes the rows may refer to (used to tell the axis order apart).

    Returns
    -------
    dict
        ``"evals"`` (Nr, K) float64 λ1..λK (column 0 = λ0 dropped); ``"vertices"`` and
        ``"faces"``: lists of Nr per-shape arrays ((n_i, 3) float32, (m_i, 3) int64
        0-based), or None when the file holds only eigenvalues.
    """
    data = read_mat_variables(
        path,
        ["all_evals_FEM3", *REMESHED_VERTEX_VARS, *REMESHED_FACE_VARS],
        required=["all_evals_FEM3"],
    )
    limit = n_rows_max if n_rows_max is not None else np.inf
    raw = _orient(
        *data["all_evals_FEM3"],
        lambda s: len(s) == 2 and 1 <= s[0] <= limit,
        f"{path}: all_evals_FEM3",
        f"[Nr <= {limit}, >=2]",
    )
    evals = _drop_lambda0(raw, f"{path}: all_evals_FEM3")
    n_rows = evals.shape[0]
    vname = next((n for n in REMESHED_VERTEX_VARS if n in data), None)
    fname = next((n for n in REMESHED_FACE_VARS if n in data), None)
    if vname is None or fname is None:
        if vname or fname:
            log.warning(
                "%s: found %s but not its %s; importing eigenvalues only",
                path,
                vname or fname,
                "faces" if vname else "vertices",
            )
        return {"evals": evals, "vertices": None, "faces": None}
    value, matlab = data[vname]
    if isinstance(value, list):
        verts = [
            _orient(
                v, matlab, lambda s: len(s) == 2 and s[1] == 3, f"{path}: {vname}[{i}]", "[n_i, 3]"
            ).astype(np.float32)
            for i, v in enumerate(value)
        ]
    else:
        stacked = _orient(
            value,
            matlab,
            lambda s: len(s) == 3 and s[0] == n_rows and s[2] == 3,
            f"{path}: {vname}",
            f"[Nr={n_rows}, n, 3]",
        )
        verts = list(stacked.astype(np.float32))
    if len(verts) != n_rows:
        raise InputError(f"{path}: {vname} holds {len(verts)} shapes, all_evals_FEM3 {n_rows}")
    fvalue, fmatlab = data[fname]
    if isinstance(fvalue, list):
        if len(fvalue) != n_rows:
            raise InputError(f"{path}: {fname} holds {len(fvalue)} face arrays, expected {n_rows}")
        faces = [
            _matlab_faces((fv, fmatlab), len(v), f"{path}: {fname}[{i}]")
            for i, (fv, v) in enumerate(zip(fvalue, verts, strict=True))
        ]
    else:
        shared = _matlab_faces((fvalue, fmatlab), min(len(v) for v in verts), f"{path}: {fname}")
        faces = [shared] * n_rows
    return {"evals": evals, "vertices": verts, "faces": faces}


def load_point_index_mat(path: str | Path, n_vertices: int) -> np.ndarray:
    """``PI`` of ``PI_coma.mat``: 1-based vertex indices → sorted-as-stored 0-based (p,) int64.

    Raises
    ------
    ValueError
        Indices outside [1, n_vertices], non-integral or repeated values.
    """
    value, _ = read_mat_variables(path, ["PI"], required=["PI"])["PI"]
    index = _one_based(np.asarray(value).ravel(), n_vertices, f"{path}: PI")
    if np.unique(index).size != index.size:
        raise InputError(f"{path}: PI holds repeated vertex indices")
    return index


def authors_split(
    n_shapes: int,
    *,
    test_start_row: int,
    outlier_rows: Sequence[int],
    remeshed_rows: Sequence[int],
    datastep: int,
    val_fraction: float = 0.05,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """The authors' train/test rows of ``coma_FEM.mat`` (0-based), plus a validation draw.

    Parameters
    ----------
    n_shapes : int
        Rows of the file.
    test_start_row, outlier_rows, remeshed_rows, datastep :
        1-based conventions of :data:`AUTHORS_PROTOCOL`.
    val_fraction, seed :
        Validation rows drawn from the non-test rows off the stride (unused by the authors).

    Returns
    -------
    dict name -> ndarray int64 (0-based rows)
    """
    if not 1 <= test_start_row <= n_shapes:
        raise InputError(
            f"test_start_row={test_start_row} outside the file's rows [1, {n_shapes}]; the "
            "authors' release has 20,465 rows with the test subject from row 18531"
        )
    rows = np.arange(n_shapes)
    subjects = np.where(rows >= test_start_row - 1, "test", "train")
    # Outliers are in no split (the authors drop them from training and testing); the rows
    # reserved for remeshing figures are kept out of training and, here, of validation.
    outliers = np.isin(rows, np.asarray(outlier_rows, dtype=np.int64) - 1)
    reserved = np.isin(rows, np.asarray(remeshed_rows, dtype=np.int64) - 1) & (subjects == "train")
    return coma_split(
        subjects,
        ["test"],
        rows % datastep == 0,
        excluded=outliers | reserved,
        val_fraction=val_fraction,
        seed=seed,
    )


def import_coma_mat(
    mat_dir: str | Path,
    out: str | Path,
    *,
    faces_from: str | Path | None = None,
    protocol: Mapping[str, object] | None = None,
    val_fraction: float = 0.05,
    remeshed: Sequence[int] = (200, 500, 1000),
    options: PrepOptions = MAT_OPTIONS,
) -> Path:
    """Convert the authors' COMA ``.mat`` release into a dataset file.

    Parameters
    ----------
    mat_dir : path-like
        Folder with ``coma_FEM.mat`` and optionally ``remeshed_<res>.mat``, ``PI_coma.mat``.
    out : path-like
    faces_from : path-like, optional
        A FLAME/COMA mesh (5,023 vertices, eyeballs removed here) or a noeye mesh with the
        release's vertex count, giving the shared faces; required unless the ``.mat`` holds
        faces. Assumes ``meshes_noeye`` keeps FLAME's head vertices in their original
        order (checked: a wrong order gives edges across the face and fails).
    protocol : mapping, optional
        Overrides of :data:`AUTHORS_PROTOCOL`.
    val_fraction :
        See :func:`authors_split` (its ``seed``: ``options.seed``).
    remeshed : sequence of int
        Resolutions whose ``remeshed_<res>.mat`` are imported when present.
    options : PrepOptions
        ``K`` None (the default, :data:`MAT_OPTIONS`): keep the released eigenvalues (K =
        columns − 1, cubic FEM). An int larger than the release holds: recompute every
        spectrum with our FEM (``order``); remeshed files without meshes are then skipped
        (their spectra cannot be recomputed). ``workers``, ``seed``, ``overwrite``,
        ``progress`` as for every source.

    Returns
    -------
    Path
    """
    from spec2shape.data.store import write_dataset

    mat_dir, out = Path(mat_dir), Path(out)
    K, order, seed = options.K, options.order, options.seed

    def build() -> None:
        fem = mat_dir / "coma_FEM.mat"
        if not fem.is_file():
            raise MissingFileError(f"{fem} does not exist; expected {COMA_MAT_LAYOUT}")
        prot = {**AUTHORS_PROTOCOL, **(protocol or {})}
        meshes, evals, faces = load_coma_fem_mat(fem)
        n_shapes, n = meshes.shape[:2]
        if faces is None:
            faces = _template_faces(faces_from, n)
        _check_faces_fit(meshes[0], faces, str(fem))
        split = authors_split(n_shapes, val_fraction=val_fraction, seed=seed, **prot)
        rows = np.sort(np.concatenate(list(split.values())))
        remap = np.full(n_shapes, -1, dtype=np.int64)
        remap[rows] = np.arange(rows.size)
        recompute = K is not None and K > evals.shape[1]
        K_file = K if recompute else (evals.shape[1] if K is None else K)
        if not recompute and order != 3:
            raise InputError(
                f"the released eigenvalues are cubic FEM (order 3), order={order} requested; "
                f"pass K > {evals.shape[1]} to recompute every spectrum with order {order}"
            )
        test_rows = remap[split["test"]]
        variants = {}
        for res in remeshed:
            path = mat_dir / f"remeshed_{res}.mat"
            if not path.is_file():
                log.info("%s not found: no res%d variant", path, res)
                continue
            rem = load_remeshed_mat(path, n_rows_max=test_rows.size)
            nr = rem["evals"].shape[0]
            if rem["vertices"] is None:
                if recompute:
                    log.warning(
                        "%s holds no meshes: skipped, its eigenvalues cannot be "
                        "recomputed with K=%d",
                        path,
                        K_file,
                    )
                    continue
                # Eigenvalue-only variant: shapes without geometry (0 vertices, 0 faces).
                rem["vertices"] = [np.zeros((0, 3), np.float32)] * nr
                rem["faces"] = [np.zeros((0, 3), np.int64)] * nr
            if not recompute and rem["evals"].shape[1] < K_file:
                raise InputError(
                    f"{path}: all_evals_FEM3 holds {rem['evals'].shape[1]} "
                    f"eigenvalues, coma_FEM.mat {K_file}; pass K<= the smaller"
                )
            variants[f"res{res}"] = {
                "vertices": rem["vertices"],
                "faces": rem["faces"],
                "source_index": test_rows[:nr],
                **({} if recompute else {"evals": rem["evals"][:, :K_file]}),
            }
        point_index = None
        pi = mat_dir / "PI_coma.mat"
        if pi.is_file():
            point_index = load_point_index_mat(pi, n)
        write_dataset(
            out,
            vertices=meshes[rows],
            faces=faces,
            K=K_file,
            split={name: remap[idx] for name, idx in split.items()},
            labels={"mat_row": (rows + 1).astype(np.int64)},
            points=None if point_index is None else meshes[rows][:, point_index],
            point_index=point_index,
            variants=variants,
            evals=None if recompute else evals[rows, :K_file],
            evals_meta=None
            if recompute
            else {"order": 3, "normalize": "none", "source": "noeye_evals_FEM3 (authors' release)"},
            attrs={
                "source": str(mat_dir.resolve()),
                "generator": "spec2shape.sources.coma.import_coma_mat",
                "length_unit": "m",  # COMA registrations are in metres
                "parameters": {
                    "protocol": {
                        k: list(v) if isinstance(v, tuple) else v for k, v in prot.items()
                    },
                    "val_fraction": val_fraction,
                    "faces_from": str(faces_from),
                    "remeshed": list(remeshed),
                    "K": K,
                },
                "seed": seed,
            },
            overwrite=options.overwrite,
        )
        log.info(
            "coma (.mat): %d of %d rows (%s), variants %s -> %s",
            rows.size,
            n_shapes,
            {k: len(v) for k, v in split.items()},
            sorted(variants),
            out,
        )

    return build_or_resume(out, build, options)


def _template_faces(faces_from: str | Path | None, n: int) -> np.ndarray:
    """Faces for noeye meshes of ``n`` vertices from a FLAME or noeye template mesh."""
    if faces_from is None:
        raise InputError(
            "coma_FEM.mat holds no faces: pass faces_from (--faces-from) with a FLAME/COMA "
            "mesh, e.g. any raw COMA .ply (5,023 vertices) or FLAME's template"
        )
    v, f = load_mesh(faces_from)
    if v.shape[0] == n:
        return f
    keep, faces = noeye_vertices(f, v.shape[0])
    if keep.size != n:
        raise InputError(
            f"{faces_from}: {v.shape[0]} vertices ({keep.size} without eyeballs) do not match "
            f"the {n} vertices of meshes_noeye; use a mesh of the same topology"
        )
    return faces


def _check_faces_fit(vertices: np.ndarray, faces: np.ndarray, source: str) -> None:
    """Reject faces that do not belong to these vertices (wrong order or topology)."""
    v, f = validate_mesh(vertices, faces, source=f"{source} (shape 0 with the faces)")
    edges = np.linalg.norm(v[f] - v[np.roll(f, 1, axis=1)], axis=2)
    diag = np.linalg.norm(v.max(0) - v.min(0))
    if edges.max() > _MAX_EDGE_FRACTION * diag:
        raise InputError(
            f"{source}: with the given faces the longest edge is {edges.max():.3g}, "
            f"{edges.max() / diag:.0%} of the bounding-box diagonal: the faces do not match "
            "the vertex order of meshes_noeye (use a template of the same topology)"
        )
