"""Inputs of the applications: spectra and shapes from files or from the run's test set.

Every application takes its inputs as plain arrays; this module turns what a user names on
the command line into those arrays, and fails with the input's name and the fix otherwise.

* A **spectrum** (``λ1..λk``, the model's k) comes from

  - a mesh file of any resolution and connectivity (``.obj/.ply/.off/.stl``, optionally
    ``.gz``): its cubic-FEM spectrum (:func:`spec2shape.spectral.mesh_spectrum`, the
    training data's order and normalisation), the super-resolution input;
  - an eigenvalue file (``.npy`` or whitespace-separated ``.txt``/``.csv``, at least k
    values, λ0 = 0 excluded — what the ``spectrum`` tool writes): the first k are used;
  - ``test:<i>``, the i-th shape of the run's test split, with its stored spectrum.

* A **shape** (the input of E: the pose shape of style transfer, the point cloud of
  spectrum estimation) must be in the model's representation: a mesh with the training
  connectivity's vertex count for mesh models, a point cloud (any number of points) for
  PointNet models, or ``test:<i>``.

:class:`RunData` reads the run's dataset file once (shapes, faces, spectra, splits, labels,
factors) through the validated reader; the applications use it for baselines, ground
truth and test-set inputs.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spec2shape.data.store import open_dataset
from spec2shape.geometry.io import MESH_FORMATS, load_mesh, load_points
from spec2shape.spectral import mesh_spectrum

log = logging.getLogger(__name__)

__all__ = [
    "EIGENVALUE_FORMATS",
    "RunData",
    "Spectrum",
    "load_shape",
    "load_spectrum",
    "parse_test_index",
    "read_eigenvalues",
    "write_eigenvalues",
]

EIGENVALUE_FORMATS = ("npy", "txt", "csv")
TEST_PREFIX = "test:"


def _ext(path: str | os.PathLike) -> str:
    name = Path(path).name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    return name.rsplit(".", 1)[-1] if "." in name else ""


def parse_test_index(spec) -> int | None:
    """``"test:12"`` or an int → 12; anything else → None."""
    if isinstance(spec, int | np.integer):
        return int(spec)
    text = str(spec).strip()
    if text.startswith(TEST_PREFIX):
        value = text[len(TEST_PREFIX) :]
        if not value.isdigit():
            raise ValueError(f"input {spec!r}: write test-set inputs as test:<index>, e.g. test:0.")
        return int(value)
    return None


@dataclass
class RunData:
    """The arrays of a trained run's dataset file (one read, kept in memory).

    Attributes
    ----------
    path : Path
    vertices : (N, n, d) float64, shared connectivity
    faces : (m, 3) int64
    evals : (N, k) float64, the model's k
    splits : name -> (n_split,) int64 file rows
    labels, factors : name -> (N,) arrays (empty when the file has none)
    points : (N, p, d) float64 or None, the stored point subsets
    attrs : the file's provenance attributes
    evals_attrs : attributes of the spectra (order, normalisation)
    """

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    evals: np.ndarray
    splits: dict[str, np.ndarray]
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    factors: dict[str, np.ndarray] = field(default_factory=dict)
    points: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)
    evals_attrs: dict = field(default_factory=dict)

    @classmethod
    def open(cls, path: str | os.PathLike, k: int) -> RunData:
        """Read ``path`` (HDF5, shapes in correspondence) with the first k eigenvalues."""
        with open_dataset(path) as ds:
            if not ds.shared_faces:
                raise ValueError(
                    f"{path}: shapes do not share one connectivity; the applications need the "
                    "training set of a mesh-correspondence dataset."
                )
            return cls(
                path=Path(path),
                vertices=np.asarray(ds.load_vertices(), dtype=np.float64),
                faces=np.asarray(ds.load_faces(), dtype=np.int64),
                evals=np.asarray(ds.evals_for(int(k)), dtype=np.float64),
                splits={name: ds.split_indices(name) for name in ds.split_names},
                labels=dict(ds.labels),
                factors=dict(ds.factors),
                points=None if ds.points is None else np.asarray(ds.points, dtype=np.float64),
                attrs=dict(ds.attrs),
                evals_attrs=dict(ds.evals_attrs),
            )

    @classmethod
    def of_run(cls, run, **overrides) -> RunData:
        """The dataset a :class:`~spec2shape.runs.checkpoints.TrainedRun` was trained on.

        Its path comes from :meth:`TrainedRun.data_config` (``overrides``: data keys, e.g.
        ``path=`` for a moved dataset).
        """
        return cls.open(run.data_config(**overrides).path, run.k)

    @property
    def k(self) -> int:
        return int(self.evals.shape[1])

    @property
    def order(self) -> int:
        """FEM order of the stored spectra (3 unless the file names another valid order)."""
        order = int(self.evals_attrs.get("order", 3))
        return order if order in (1, 2, 3) else 3

    @property
    def normalize(self) -> str:
        """Normalisation of the stored spectra (``"none"`` unless the file says otherwise)."""
        value = self.evals_attrs.get("normalize", "none")
        return "none" if value in (None, "", False) else str(value)

    def rows(self, split: str) -> np.ndarray:
        if split not in self.splits:
            raise ValueError(
                f"{self.path}: no {split!r} split; the file has {sorted(self.splits)}."
            )
        return self.splits[split]

    def test_row(self, i: int) -> int:
        """File row of the i-th test shape."""
        rows = self.rows("test")
        if not 0 <= i < rows.size:
            raise ValueError(
                f"test:{i} is out of range: {self.path} has {rows.size} test shapes "
                f"(test:0 .. test:{rows.size - 1})."
            )
        return int(rows[i])

    def train_evals(self) -> np.ndarray:
        return self.evals[self.rows("train")]

    def train_vertices(self) -> np.ndarray:
        return self.vertices[self.rows("train")]


@dataclass
class Spectrum:
    """An input spectrum and where it came from.

    ``vertices``/``faces`` hold the mesh it was computed on (None for eigenvalue files);
    ``row`` the dataset row of a ``test:<i>`` input.
    """

    evals: np.ndarray
    name: str
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    row: int | None = None


def read_eigenvalues(path: str | os.PathLike, k: int) -> np.ndarray:
    """λ1..λk from a ``.npy`` or text file of at least k non-negative finite values.

    Raises
    ------
    FileNotFoundError
        Missing file.
    ValueError
        Unknown extension, unreadable file, fewer than k values, NaN/inf or negative values,
        or a file starting with λ0 = 0.
    """
    src = os.fspath(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"eigenvalue file {src} does not exist.")
    ext = _ext(path)
    try:
        if ext == "npy":
            values = np.load(path, allow_pickle=False)
        elif ext in ("txt", "csv"):
            values = np.loadtxt(path, delimiter="," if ext == "csv" else None, ndmin=1)
        else:
            raise ValueError(
                f"{src}: unknown eigenvalue file type {ext!r}; use one of {EIGENVALUE_FORMATS}."
            )
    except (OSError, ValueError) as err:
        if "unknown eigenvalue" in str(err):
            raise
        raise ValueError(f"{src}: could not be read as eigenvalues ({err}).") from err
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size < k:
        raise ValueError(
            f"{src}: holds {values.size} eigenvalues but the model needs k={k}; compute at "
            f"least {k} (python src/spectrum.py <mesh> --k {k})."
        )
    if not np.isfinite(values).all() or (values < 0).any():
        raise ValueError(f"{src}: eigenvalues must be finite and >= 0.")
    if values[0] <= 1e-12 * max(values.max(), 1e-300):
        raise ValueError(
            f"{src}: starts with λ0 = 0; pass λ1..λk (the constant mode excluded), as "
            "src/spectrum.py writes them."
        )
    return values[:k]


def write_eigenvalues(path: str | os.PathLike, evals) -> Path:
    """Write eigenvalues to ``.npy`` (float64) or ``.txt`` (one per line, 17 digits)."""
    path = Path(path)
    values = np.asarray(evals, dtype=np.float64).ravel()
    ext = _ext(path)
    if ext == "npy":
        np.save(path, values)
    elif ext == "txt":
        np.savetxt(path, values, fmt="%.17g")
    else:
        raise ValueError(f"{path}: eigenvalues are written as .npy or .txt, not {ext!r}.")
    return path


def load_spectrum(
    spec,
    k: int,
    data: RunData | None = None,
    *,
    order: int | None = None,
    normalize: str | None = None,
) -> Spectrum:
    """A spectrum input (mesh file, eigenvalue file or ``test:<i>``); see the module docstring.

    ``order``/``normalize`` default to the run data's (else 3 / "none"), so a mesh's spectrum
    is computed as the training spectra were.
    """
    index = parse_test_index(spec)
    if index is not None:
        if data is None:
            raise ValueError(f"input {spec!r} needs the run's dataset (a test-set index).")
        row = data.test_row(index)
        return Spectrum(
            data.evals[row, :k].copy(), f"test:{index}", data.vertices[row], data.faces, row
        )
    path = Path(str(spec))
    if not path.exists():
        raise FileNotFoundError(
            f"input {spec!r} does not exist; pass a mesh file ({'/'.join(MESH_FORMATS)}), an "
            f"eigenvalue file ({'/'.join(EIGENVALUE_FORMATS)}) or test:<index>."
        )
    ext = _ext(path)
    if ext in EIGENVALUE_FORMATS:
        return Spectrum(read_eigenvalues(path, k), path.name)
    if ext not in MESH_FORMATS:
        raise ValueError(
            f"{path}: unknown input type {ext!r}; pass a mesh ({'/'.join(MESH_FORMATS)}) or "
            f"eigenvalues ({'/'.join(EIGENVALUE_FORMATS)})."
        )
    vertices, faces = load_mesh(path)
    order = order if order is not None else (data.order if data else 3)
    normalize = normalize if normalize is not None else (data.normalize if data else "none")
    evals = mesh_spectrum(
        vertices, faces, k=k, order=order, normalize=normalize, component="largest"
    )
    log.info("%s: %d vertices, λ1..λ%d computed (order %d)", path, len(vertices), k, order)
    return Spectrum(evals, path.name, vertices, faces)


def load_shape(spec, mode: str, n_vertices: int | None, data: RunData | None = None):
    """A shape input of E: ``(vertices (n, 3), faces or None, name)``.

    Parameters
    ----------
    spec : str or int
        Mesh file, point-cloud file, or ``test:<i>``.
    mode : {"mesh", "points"}
        The model's input representation (``TrainedRun.mode``).
    n_vertices : int or None
        Vertices of the training connectivity (mesh models).
    data : RunData, optional
        Needed for ``test:<i>`` inputs.
    """
    index = parse_test_index(spec)
    if index is not None:
        if data is None:
            raise ValueError(f"input {spec!r} needs the run's dataset (a test-set index).")
        row = data.test_row(index)
        if mode == "points":
            pts = data.points[row] if data.points is not None else data.vertices[row]
            return pts, None, f"test:{index}"
        return data.vertices[row], data.faces, f"test:{index}"
    path = Path(str(spec))
    if not path.exists():
        raise FileNotFoundError(
            f"shape input {spec!r} does not exist; pass a file or test:<index>."
        )
    if mode == "points":
        return load_points(path), None, path.name
    try:
        vertices, faces = load_mesh(path)
    except ValueError as err:
        if "point cloud" in str(err):
            raise ValueError(
                f"{path} is a point cloud but the checkpoint is a mesh model (its encoder reads "
                f"the {n_vertices} vertices of the training connectivity); pass a mesh in that "
                "connectivity, or a PointNet checkpoint (model=pointnet) for point clouds."
            ) from err
        raise
    if n_vertices is not None and vertices.shape[0] != n_vertices:
        raise ValueError(
            f"{path}: {vertices.shape[0]} vertices, but this mesh model encodes shapes in the "
            f"training connectivity ({n_vertices} vertices). Give the shape as a spectrum "
            "instead (super-resolution: app=shape_from_spectrum), or a test:<index>."
        )
    return vertices, faces, path.name
