"""Inputs of the applications and the explorer: spectra and shapes from files or the test set.

This is the one loader of user inputs over a trained run: ``src/apply.py`` (through the
drivers) and the explorer page (:meth:`spec2shape.explorer.session.ExplorerSession.load_file`)
both call :func:`load_spectrum`, so they accept and refuse the same files with the same
messages (each names the input and the fix). One list of file types
(:data:`EIGENVALUE_FORMATS` here, ``MESH_FORMATS``/``POINT_FORMATS`` of
:mod:`spec2shape.geometry.io`), one component policy (:data:`COMPONENT_POLICY`), one
reading of the run's spectrum settings (:attr:`RunData.settings`, a
:class:`~spec2shape.spectral.settings.SpectrumSettings` read from the file), one eigenvalue check
(:func:`check_eigenvalues`) and one out-of-training-range warning (:func:`range_warning`).

* A **spectrum** (``λ1..λk``, the model's k) comes from

  - a mesh file of any resolution and connectivity (``.obj/.ply/.off/.stl``, optionally
    ``.gz``): its FEM spectrum computed with the training data's recorded settings
    (:meth:`SpectrumSettings.spectrum`), the super-resolution input. A mesh of several
    connected components keeps its largest (:data:`COMPONENT_POLICY` ``"largest"``) with a
    warning that says how much was dropped and, when vertices coincide, that a seam was
    split and how to weld it;
  - a point cloud (``.xyz``, a PLY without faces, or a ``(p, 3)`` ``.npy`` array): ρ(E(P))
    for a point-cloud model with ρ, else the Belkin et al. point-cloud Laplacian;
  - an eigenvalue file (a 1-D ``.npy`` or whitespace-separated ``.txt``/``.csv``, at least
    k values λ1..λk, finite, positive and ascending, λ0 = 0 excluded — what the
    ``spectrum`` tool writes): the first k are used;
  - ``test:<i>``, the i-th shape of the run's test split, with its stored spectrum.

  A spectrum whose eigenvalues lie far outside the training range (more than a factor
  :data:`RANGE_FACTOR` beyond the training minimum or maximum of some λ_i: usually another
  length unit, or a shape unlike the training set) is decoded with a warning naming the
  eigenvalue and how far it is.

* A **shape** (the input of E: the pose shape of style transfer, the point cloud of
  spectrum estimation) must be in the model's representation: a mesh with the training
  connectivity's vertex count for mesh models, a point cloud (any number of points) for
  PointNet models, or ``test:<i>``.

:class:`RunData` reads the run's dataset file once (shapes, faces, spectra, splits, labels,
factors) through the validated reader; the applications use it for baselines, ground
truth and test-set inputs. ``Run.data()`` (:mod:`spec2shape.runs.run`) opens it from the run's
restored data config — the config ``Run.datamodule()`` builds the batches from — so the arrays
and the batches come from one file and one config.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from spec2shape.data.reader import invalid_evals
from spec2shape.data.store import open_dataset
from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.io import (
    MESH_FORMATS,
    POINT_FORMATS,
    NoFacesError,
    check_readable,
    load_mesh,
    load_points,
)
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

__all__ = [
    "COMPONENT_POLICY",
    "EIGENVALUE_FORMATS",
    "INPUT_FORMATS",
    "RANGE_FACTOR",
    "RunData",
    "Spectrum",
    "check_eigenvalues",
    "load_shape",
    "load_spectrum",
    "parse_test_index",
    "range_warning",
    "read_eigenvalues",
    "write_eigenvalues",
]

EIGENVALUE_FORMATS = ("npy", "txt", "csv")
# Every file type an input may have (.npy: 1-D eigenvalues or a (p, 3) point cloud).
INPUT_FORMATS = tuple(dict.fromkeys(MESH_FORMATS + POINT_FORMATS + EIGENVALUE_FORMATS))
TEST_PREFIX = "test:"
# A mesh input of several connected components: keep the largest, with a warning.
COMPONENT_POLICY = "largest"
# A spectrum input is out of the training range when some λ_i is below min_i / RANGE_FACTOR
# or above max_i · RANGE_FACTOR (min/max over the training spectra).
RANGE_FACTOR = 2.0


def check_eigenvalues(values, k: int, source: str) -> np.ndarray:
    """λ1..λk of an eigenvalue input, or an :class:`InputError` naming ``source`` and the fix.

    The values must be at least k, finite, positive (λ0 = 0 excluded) and ascending (up to
    the dataset reader's round-off tolerance, ``data.reader.EVALS_RTOL``).
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    fix = f"compute them with `python src/spectrum.py <mesh> --k {k}`"
    if values.size < k:
        raise InputError(
            f"{source}: holds {values.size} eigenvalues but the model needs k={k}; {fix} (or more)."
        )
    bad = invalid_evals(values[None])
    if bad["NaN/inf"].size:
        where = np.flatnonzero(~np.isfinite(values))
        raise InputError(
            f"{source}: {where.size} eigenvalues are NaN or infinite (λ{where[0] + 1} first); "
            f"{fix}."
        )
    if bad["negative"].size:
        where = np.flatnonzero(values < 0)
        raise InputError(
            f"{source}: {where.size} eigenvalues are negative (λ{where[0] + 1} = "
            f"{values[where[0]]:.4g}); Laplace–Beltrami eigenvalues are >= 0: {fix}."
        )
    if values[0] <= 1e-12 * max(values.max(), 1e-300):
        raise InputError(
            f"{source}: starts with λ0 = 0; pass λ1..λk (the constant mode excluded), as "
            "src/spectrum.py writes them."
        )
    if bad["unsorted"].size:
        i = int(np.flatnonzero(np.diff(values) < 0)[0])
        raise InputError(
            f"{source}: eigenvalues are not ascending (λ{i + 1} = {values[i]:.6g} > "
            f"λ{i + 2} = {values[i + 1]:.6g}); pass λ1 <= λ2 <= ... in order ({fix})."
        )
    return values[:k]


def range_warning(evals, train_evals, name: str) -> str | None:
    """Warn (log) when a spectrum lies far outside the training spectra; returns the message.

    Parameters
    ----------
    evals : (k,) float
        The input spectrum λ1..λk.
    train_evals : (N, k) float
        The training spectra.
    name : str
        The input's name, for the message.

    Returns
    -------
    str or None
        The warning (the eigenvalue furthest out, its factor beyond the training range, how
        many are out), None when every λ_i lies within a factor :data:`RANGE_FACTOR` of the
        training range of λ_i.
    """
    evals = np.asarray(evals, dtype=np.float64).ravel()
    train = np.asarray(train_evals, dtype=np.float64).reshape(-1, evals.size)
    lo, hi = train.min(axis=0), train.max(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.maximum(evals / np.maximum(hi, 1e-300), lo / np.maximum(evals, 1e-300))
    out = np.flatnonzero(factor > RANGE_FACTOR)
    if out.size == 0:
        return None
    i = int(out[np.argmax(factor[out])])
    side = "above the training maximum" if evals[i] > hi[i] else "below the training minimum"
    message = (
        f"{name}: its spectrum is outside the training range, so the decoded shape is an "
        f"extrapolation: λ{i + 1} = {evals[i]:.4g} is {factor[i]:.3g}× {side} (training "
        f"λ{i + 1} in [{lo[i]:.4g}, {hi[i]:.4g}]); {out.size} of {evals.size} eigenvalues are "
        f"more than {RANGE_FACTOR:g}× outside. Is the input in the training data's length "
        "unit, and of the same kind of shape?"
    )
    log.warning("%s", message)
    return message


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
            raise InputError(f"input {spec!r}: write test-set inputs as test:<index>, e.g. test:0.")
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
    evals_attrs : attributes of the spectra (their :class:`SpectrumSettings`, K)
    config : the resolved data config it was opened from (``Run.data()``), or None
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
    config: DictConfig | None = field(default=None, repr=False)

    @classmethod
    def open(cls, path: str | os.PathLike, k: int, config: DictConfig | None = None) -> RunData:
        """Read ``path`` (HDF5, shapes in correspondence) with the first k eigenvalues;
        ``config`` is the data config it comes from (kept for :meth:`datamodule`). With a
        ``fold`` in ``config`` (``data.fold=i`` of a leave-one-subject-out file) the splits
        are that fold's, as training had them, not the file's ``split`` field."""
        from spec2shape.data.datamodules import read_fold

        fold = None if config is None else config.get("fold")
        with open_dataset(path) as ds:
            if not ds.shared_faces:
                raise InputError(
                    f"{path}: shapes do not share one connectivity; the applications need the "
                    "training set of a mesh-correspondence dataset."
                )
            return cls(
                path=Path(path),
                vertices=np.asarray(ds.load_vertices(), dtype=np.float64),
                faces=np.asarray(ds.load_faces(), dtype=np.int64),
                evals=np.asarray(ds.evals_for(int(k)), dtype=np.float64),
                splits=(
                    {name: ds.split_indices(name) for name in ds.split_names}
                    if fold is None
                    else read_fold(path, int(fold))[0]
                ),
                labels=dict(ds.labels),
                factors=dict(ds.factors),
                points=None if ds.points is None else np.asarray(ds.points, dtype=np.float64),
                attrs=dict(ds.attrs),
                evals_attrs=dict(ds.evals_attrs),
                config=config,
            )

    @property
    def k(self) -> int:
        return int(self.evals.shape[1])

    @property
    def settings(self) -> SpectrumSettings:
        """How the stored spectra were computed (and a loaded mesh's must be)."""
        return SpectrumSettings.from_attrs(self.evals_attrs, source=str(self.path))

    def rows(self, split: str) -> np.ndarray:
        if split not in self.splits:
            raise InputError(
                f"{self.path}: no {split!r} split; the file has {sorted(self.splits)}."
            )
        return self.splits[split]

    def test_row(self, i: int) -> int:
        """File row of the i-th test shape."""
        rows = self.rows("test")
        if not 0 <= i < rows.size:
            raise InputError(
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
    """λ1..λk from a 1-D ``.npy`` or a text file (:func:`check_eigenvalues`).

    Raises
    ------
    MissingFileError
        Missing file.
    InputError
        A directory or empty file, unknown extension, unreadable file, a ``.npy`` that is
        not 1-D, or values refused by :func:`check_eigenvalues`.
    """
    src = os.fspath(path)
    check_readable(path, "eigenvalue")
    ext = _ext(path)
    if ext not in EIGENVALUE_FORMATS:
        raise InputError(
            f"{src}: unknown eigenvalue file type {ext!r}; use one of {EIGENVALUE_FORMATS}."
        )
    try:
        if ext == "npy":
            values = np.load(path, allow_pickle=False)
        else:
            values = np.loadtxt(path, delimiter="," if ext == "csv" else None, ndmin=1)
    except (OSError, ValueError) as err:
        raise InputError(
            f"{src}: could not be read as eigenvalues ({str(err).splitlines()[0]}); write "
            "λ1..λk one per line (.txt) or as a 1-D .npy array."
        ) from err
    values = np.asarray(values)
    if values.ndim > 1 and max(values.shape) != values.size:
        raise InputError(f"{src}: an array of shape {values.shape}, not a 1-D list of eigenvalues.")
    return check_eigenvalues(values, k, src)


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
        raise InputError(f"{path}: eigenvalues are written as .npy or .txt, not {ext!r}.")
    return path


def load_spectrum(
    spec,
    k: int,
    data: RunData | None = None,
    *,
    settings: SpectrumSettings | None = None,
    model=None,
    train_evals: np.ndarray | None = None,
) -> Spectrum:
    """A spectrum input (mesh, point cloud, eigenvalue file or ``test:<i>``; module docstring).

    Parameters
    ----------
    spec : str, path-like or int
    k : int
        The model's k.
    data : RunData, optional
        The run's dataset: ``test:<i>`` inputs, spectrum settings and training range.
    settings : SpectrumSettings, optional
        How a mesh input's spectrum is computed; default the run data's
        (:attr:`RunData.settings`), so it is computed as the training spectra were.
    model : SpectralAutoencoder, optional
        A point-cloud model with ρ gives the spectrum of a point-cloud input as ρ(E(P)).
    train_evals : (N, k) array, optional
        Training spectra for :func:`range_warning` (default: the run data's training split).

    Raises
    ------
    MissingFileError, InputError
        Each naming the input and the fix.
    """
    index = parse_test_index(spec)
    if index is not None:
        if data is None:
            raise InputError(f"input {spec!r} needs the run's dataset (a test-set index).")
        row = data.test_row(index)
        return Spectrum(
            data.evals[row, :k].copy(), f"test:{index}", data.vertices[row], data.faces, row
        )
    path = Path(str(spec))
    if not path.exists() and not path.is_symlink():
        raise MissingFileError(
            f"input {str(spec)!r} does not exist; pass a mesh file ({'/'.join(MESH_FORMATS)}), "
            f"a point cloud ({'/'.join(POINT_FORMATS)}), an eigenvalue file "
            f"({'/'.join(EIGENVALUE_FORMATS)}) or test:<index>."
        )
    check_readable(path, "mesh, point-cloud or eigenvalue")
    ext = _ext(path)
    if ext not in INPUT_FORMATS:
        raise InputError(
            f"{path}: unknown input type {ext!r}; pass a mesh ({'/'.join(MESH_FORMATS)}), a "
            f"point cloud ({'/'.join(POINT_FORMATS)}) or eigenvalues "
            f"({'/'.join(EIGENVALUE_FORMATS)})."
        )
    if data is not None:
        settings = data.settings if settings is None else settings
        train_evals = data.train_evals() if train_evals is None else train_evals
    settings = SpectrumSettings() if settings is None else settings
    if ext in ("txt", "csv") or (ext == "npy" and _is_1d_npy(path)):
        s = Spectrum(read_eigenvalues(path, k), path.name)
    elif ext in MESH_FORMATS and not _ply_without_faces(path, ext):
        vertices, faces = load_mesh(path)
        evals = settings.spectrum(vertices, faces, k, component=COMPONENT_POLICY, source=str(path))
        log.info(
            "%s: %d vertices, λ1..λ%d computed (%s)", path, len(vertices), k, settings.describe()
        )
        s = Spectrum(evals, path.name, vertices, faces)
    else:
        points = load_points(path)
        s = Spectrum(_point_cloud_spectrum(points, k, model), path.name, points, None)
    if train_evals is not None:
        range_warning(s.evals, np.asarray(train_evals)[:, :k], s.name)
    return s


def _is_1d_npy(path: Path) -> bool:
    """A ``.npy`` holding a 1-D array (eigenvalues) rather than a (p, 3) point cloud."""
    try:
        return np.load(path, allow_pickle=False, mmap_mode="r").ndim == 1
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a readable .npy array ({err}).") from err


def _ply_without_faces(path: Path, ext: str) -> bool:
    """A PLY file that holds only vertices (a point cloud)."""
    if ext != "ply":
        return False
    try:
        load_mesh(path)
    except NoFacesError:
        return True
    return False


def _point_cloud_spectrum(points: np.ndarray, k: int, model=None) -> np.ndarray:
    """ρ(E(P)) of a point-cloud model with ρ (P subsampled, seeded, to its points per cloud),
    else the Belkin et al. point-cloud Laplacian's λ1..λk."""
    from spec2shape.spectral import point_cloud_spectrum

    if model is not None and model.hparams.recon == "chamfer" and model.rho is not None:
        import torch

        n = model.hparams.n_vertices
        if n is not None and len(points) > n:
            points = points[np.random.default_rng(0).choice(len(points), n, replace=False)]
        with torch.no_grad():
            x = torch.as_tensor(points, dtype=torch.float32)[None]
            return model.spectrum_from_shape(x)[0].double().numpy()
    return point_cloud_spectrum(points, k=k)


def load_shape(spec, mode: str, n_vertices: int | None, data: RunData | None = None):
    """A shape input of E: ``(vertices (n, 3), faces or None, name)``.

    Parameters
    ----------
    spec : str or int
        Mesh file, point-cloud file, or ``test:<i>``.
    mode : {"mesh", "points"}
        The model's input representation (``Run.mode``).
    n_vertices : int or None
        Vertices of the training connectivity (mesh models).
    data : RunData, optional
        Needed for ``test:<i>`` inputs.
    """
    index = parse_test_index(spec)
    if index is not None:
        if data is None:
            raise InputError(f"input {spec!r} needs the run's dataset (a test-set index).")
        row = data.test_row(index)
        if mode == "points":
            pts = data.points[row] if data.points is not None else data.vertices[row]
            return pts, None, f"test:{index}"
        return data.vertices[row], data.faces, f"test:{index}"
    path = Path(str(spec))
    if not path.exists():
        raise MissingFileError(f"shape input {spec!r} does not exist; pass a file or test:<index>.")
    if mode == "points":
        return load_points(path), None, path.name
    try:
        vertices, faces = load_mesh(path)
    except NoFacesError as err:
        raise InputError(
            f"{path} is a point cloud but the checkpoint is a mesh model (its encoder reads "
            f"the {n_vertices} vertices of the training connectivity); pass a mesh in that "
            "connectivity, or a PointNet checkpoint (model=pointnet) for point clouds."
        ) from err
    if n_vertices is not None and vertices.shape[0] != n_vertices:
        raise InputError(
            f"{path}: {vertices.shape[0]} vertices, but this mesh model encodes shapes in the "
            f"training connectivity ({n_vertices} vertices). Give the shape as a spectrum "
            "instead (super-resolution: app=shape_from_spectrum), or a test:<index>."
        )
    return vertices, faces, path.name
