"""LightningDataModule over a dataset file (mesh or point-cloud mode, first k eigenvalues)."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytorch_lightning as pl
from torch.utils.data import DataLoader

from spec2shape.config import check_int, check_output_file
from spec2shape.data.datasets import EpochSampler, MeshSpectrumDataset, PointSpectrumDataset
from spec2shape.data.store import default_prepare_hint, open_dataset
from spec2shape.errors import ConfigError, InputError, MissingFileError
from spec2shape.spectral.boundary import check_boundary

log = logging.getLogger(__name__)

MODES = ("mesh", "points")


class VariantData(NamedTuple):
    """A resolution variant for evaluation: per-shape ``vertices`` (n_i, d) float32 and
    ``faces`` (m_i, 3) int64, ``evals`` (Nv, k) float64, ``source_index`` (Nv,) int64."""

    vertices: list[np.ndarray]
    faces: list[np.ndarray]
    evals: np.ndarray
    source_index: np.ndarray


def _resolved(path: Path) -> Path:
    return Path(os.path.abspath(os.path.expanduser(path)))


class SpectralDataModule(pl.LightningDataModule):
    """Shapes (or point clouds) with their first ``k`` Laplace–Beltrami eigenvalues.

    Batches are dicts: ``"vertices"`` (B, n, d) float32 (mesh mode) or ``"points"`` (B, p, d)
    float32 (points mode), ``"evals"`` (B, k) float32 (λ1..λk), ``"index"`` (B,) int64 (file
    row). Splits come from the file's ``split`` field.

    Parameters
    ----------
    path : path-like
        Dataset file (``docs/dataset_format.md``).
    k : int
        Eigenvalues per shape (the first k of the stored K).
    mode : {"mesh", "points"}
        Mesh mode needs shared connectivity.
    batch_size, num_workers, pin_memory :
        DataLoader settings.
    n_points : int or float, optional
        Points mode: points per shape, taken from the stored ``points`` when the file has them,
        else from the vertices. A float in (0, 1) is a fraction of the smallest shape's
        source points (0.2 = the paper's ≈20 % of the vertices). None = all stored points.
    resample_points : bool
        Points mode: draw a new subset every training epoch (validation/test stay fixed).
    points_from : {"stored", "vertices"}
        Points mode: draw the points from the file's stored ``points`` when it has them
        (default) or always from the mesh vertices (with ``n_points`` and
        ``resample_points``: a fresh ≈20 % vertex subset per shape and epoch, the paper's
        PointNet training).
    seed : int or None
        Seed of shuffling and point subsets (the configs pass the run's ``seed``); None (an
        unseeded run) uses 0, so the data order stays reproducible and equal on every rank.
    prepare : callable, optional
        ``prepare(path)`` creates the file when it is missing, or resumes it when its spectra
        are incomplete (e.g. a partial of the synthetic generator); without it a missing file
        raises with ``prepare_hint``.
    prepare_hint : str, optional
        The command that creates the file, quoted in the error.
    prepare_path : path-like, optional
        The one file ``prepare`` may create (the config's own default, e.g.
        ``${paths.data_dir}/synthetic.h5``): a missing file at any other ``path`` — a
        mistyped ``data.path`` — is an error with ``prepare_hint`` instead of thousands of
        freshly generated shapes there. None: any missing ``path``.
    boundary : {"neumann", "dirichlet"}
        Boundary condition the training expects of the stored spectra; :meth:`setup` refuses
        a file whose ``evals`` attribute ``boundary`` differs (files without the attribute
        hold Neumann spectra).
    fold : int, optional
        Take train/val/test from fold ``fold`` of the file's ``folds/split`` (F, N) instead
        of its ``split`` field (leave-one-subject-out files, ``data_prep/ict_facekit.py
        --folds``); the resolution variants are then those of the fold's test rows only.
        None: the ``split`` field. :attr:`fold_info` says which identities the fold holds out.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        k: int = 30,
        mode: str = "mesh",
        batch_size: int = 16,
        num_workers: int = 0,
        n_points: int | None = None,
        resample_points: bool = False,
        seed: int | None = 0,
        prepare: Callable[[Path], object] | None = None,
        pin_memory: bool = False,
        prepare_hint: str | None = None,
        points_from: str = "stored",
        boundary: str = "neumann",
        prepare_path: str | os.PathLike | None = None,
        fold: int | None = None,
    ):
        super().__init__()
        if fold is not None:
            fold = check_int(fold, "data.fold", minimum=0, fix="e.g. data.fold=0.")
        self.fold = fold
        self.fold_info: dict | None = None
        self.boundary = check_boundary(boundary, "SpectralDataModule")
        k = check_int(k, "data.k", fix="set model.k (data.k follows it), e.g. model.k=30.")
        batch_size = check_int(batch_size, "data.batch_size", fix="e.g. data.batch_size=16.")
        num_workers = check_int(num_workers, "data.num_workers", minimum=0)
        if points_from not in ("stored", "vertices"):
            raise InputError(f"points_from must be 'stored' or 'vertices', got {points_from!r}")
        if mode not in MODES:
            raise InputError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == "mesh" and (n_points is not None or resample_points):
            raise InputError("n_points / resample_points apply to mode='points' only")
        self.path = Path(path)
        self._k = int(k)
        self.mode = mode
        self.batch_size = int(batch_size)
        self.num_workers = int(num_workers)
        self._n_points_arg = n_points
        self.resample_points = bool(resample_points)
        self.seed = 0 if seed is None else int(seed)
        self.prepare = prepare
        self.points_from = points_from
        self.pin_memory = bool(pin_memory)
        self.prepare_hint = prepare_hint or default_prepare_hint(self.path)
        self.prepare_path = None if prepare_path is None else Path(prepare_path)
        self._loaded = False
        self._variants: dict[str, VariantData] | None = None

    # -- preparation -------------------------------------------------------------------------
    def _missing(self) -> FileNotFoundError:
        return MissingFileError(f"dataset file {self.path} does not exist; {self.prepare_hint}")

    def prepare_data(self) -> None:
        """Create the file with ``prepare`` when it is missing, else say how to create it.

        With ``prepare``, a file whose spectra are not all computed (a first-use preparation
        that was interrupted) is handed to ``prepare`` again, which resumes it (the
        ``prepare_*`` functions keep an existing file and compute only the missing rows).
        """
        if self.path.is_dir():
            raise InputError(f"data.path={self.path} is a directory; pass the dataset .h5 file.")
        if self.path.is_file():
            if self.prepare is None:
                return
            with open_dataset(self.path, prepare_hint=self.prepare_hint) as ds:
                if ds.spectra_complete:
                    return
            log.info(
                "%s: spectra not all computed (interrupted preparation?): resuming with %r",
                self.path,
                self.prepare,
            )
        elif self.prepare is None:
            raise self._missing()
        elif self.prepare_path is not None and _resolved(self.path) != _resolved(self.prepare_path):
            raise MissingFileError(
                f"dataset file {self.path} does not exist; {self.prepare_hint}. (Only the "
                f"default {self.prepare_path} is generated automatically: is data.path "
                "mistyped?)"
            )
        else:
            self._check_writable()
            log.info("%s missing: preparing it with %r", self.path, self.prepare)
        self.prepare(self.path)
        if not self.path.is_file():
            raise RuntimeError(f"prepare={self.prepare!r} returned without creating {self.path}")

    def _check_writable(self) -> None:
        """Refuse to generate the default dataset where it cannot be written, before any work
        (``paths.data_dir``, i.e. ``SPEC2SHAPE_DATA_DIR``, a file or read-only)."""
        try:
            check_output_file(self.path, "data.path")
        except ConfigError as err:
            raise ConfigError(
                f"{err} The dataset is generated at paths.data_dir (the SPEC2SHAPE_DATA_DIR "
                f"environment variable, {os.environ.get('SPEC2SHAPE_DATA_DIR', 'unset')}): "
                "point it at a writable folder."
            ) from None

    def setup(self, stage: str | None = None) -> None:
        """Load the shapes, the first k eigenvalues and the splits into memory (once)."""
        if self._loaded:
            return
        if not self.path.is_file():
            raise self._missing()
        with open_dataset(self.path, prepare_hint=self.prepare_hint) as ds:
            if self.mode == "mesh" and not ds.shared_faces:
                raise InputError(
                    f"{self.path}: shapes do not share connectivity (ragged "
                    "storage); mesh mode needs one faces array, use mode='points'"
                )
            stored = str(ds.evals_attrs.get("boundary", "neumann"))
            if stored != self.boundary:
                raise InputError(
                    f"{self.path}: field 'evals' holds {stored} spectra (attribute "
                    f"'boundary'), but the config asks for data.boundary={self.boundary!r}; set "
                    f"data.boundary={stored} or recompute them with `python data_prep/"
                    f"compute_spectra.py {self.path} --boundary {self.boundary} "
                    "--overwrite-evals`."
                )
            self._evals64 = ds.evals_for(self._k)
            self._dim = ds.dim
            self._length_unit = ds.length_unit
            self._faces = ds.load_faces().astype(np.int64) if ds.shared_faces else None
            self._n_vertices = ds.vertices(0).shape[0] if ds.shared_faces else None
            vertices = ds.load_vertices()
            stored_points = (
                ds.points if self.mode == "points" and self.points_from == "stored" else None
            )
            self._splits = {name: ds.split_indices(name) for name in ds.split_names}
        if self.fold is not None:
            self._splits, self.fold_info = read_fold(self.path, self.fold)
            log.info(
                "%s: fold %d of %d (test identity %s, validation identity %s): %s",
                self.path,
                self.fold,
                self.fold_info["n_folds"],
                self.fold_info["test_identity"],
                self.fold_info["val_identity"],
                {name: len(rows) for name, rows in self._splits.items()},
            )
        if "train" not in self._splits:
            raise InputError(
                f"{self.path}: field 'split': no 'train' split (found "
                f"{sorted(self._splits)}); re-create the file with a train split"
            )
        for name in ("val", "test"):
            if name not in self._splits:
                log.warning(
                    "%s has no %r split: %s is skipped",
                    self.path,
                    name,
                    "validation" if name == "val" else "testing",
                )
        self._vertices = vertices
        self._datasets = {
            name: self._make_dataset(rows, vertices, stored_points)
            for name, rows in self._splits.items()
        }
        self._loaded = True

    def _make_dataset(self, rows, vertices, stored_points):
        if self.mode == "mesh":
            return MeshSpectrumDataset(vertices, self._evals64, rows)
        source = stored_points if stored_points is not None else vertices
        if isinstance(self._n_points_arg, float):
            fraction = self._n_points_arg
            if not 0 < fraction < 1:
                raise InputError(f"n_points as a fraction must lie in (0, 1), got {fraction}")
            smallest = source.shape[1] if isinstance(source, np.ndarray) else min(map(len, source))
            self._n_points_arg = max(1, round(fraction * smallest))
        if self.resample_points and stored_points is None and self._n_points_arg is None:
            raise InputError("resample_points=True needs n_points (points drawn from vertices)")
        return PointSpectrumDataset(source, self._evals64, rows, self._n_points_arg, self.seed)

    # -- properties of the data --------------------------------------------------------------
    def _require_setup(self) -> None:
        if not self._loaded:
            self.setup()

    @property
    def k(self) -> int:
        return self._k

    @property
    def length_unit(self) -> str:
        """Length unit of the shapes (eigenvalues in 1/unit²), from the file's ``length_unit``
        attribute. Files written without it (e.g. before spec2shape 0.2) are taken to be in
        metres, with a warning: their objective is then the one they were trained with."""
        self._require_setup()
        if self._length_unit is None:
            log.warning(
                "%s declares no length_unit attribute: assuming metres. Set it with h5py "
                "(f.attrs['length_unit'] = 'cm') or re-create the file.",
                self.path,
            )
            self._length_unit = "m"
        return self._length_unit

    @property
    def faces(self) -> np.ndarray | None:
        """(m, 3) int64 shared faces, or None for ragged storage."""
        self._require_setup()
        return self._faces

    @property
    def n_vertices(self) -> int | None:
        """Vertices per shape (shared connectivity), else None."""
        self._require_setup()
        return self._n_vertices

    @property
    def n_points(self) -> int | None:
        """Points per cloud in points mode, None in mesh mode."""
        self._require_setup()
        return self._datasets["train"].n_points if self.mode == "points" else None

    @property
    def dim(self) -> int:
        self._require_setup()
        return self._dim

    @property
    def split_sizes(self) -> dict[str, int]:
        self._require_setup()
        return {name: len(rows) for name, rows in self._splits.items()}

    def split_indices(self, name: str) -> np.ndarray:
        """File rows of split ``name``, (n,) int64."""
        self._require_setup()
        if name not in self._splits:
            raise InputError(f"{self.path}: no {name!r} split; the file has {sorted(self._splits)}")
        return self._splits[name]

    def train_evals(self) -> np.ndarray:
        """(N_train, k) float64 λ1..λk of the training shapes (for baselines)."""
        return self.split_evals("train")

    def train_shapes(self) -> np.ndarray:
        """Training shapes as the model sees them: (N_train, n, d) float32 vertices (mesh mode)
        or (N_train, p, d) float32 fixed point subsets (points mode)."""
        return self.split_shapes("train")

    def train_labels(self, name: str) -> np.ndarray | None:
        """The training rows' values of the file's ``labels/<name>`` (e.g. ``"identity"``),
        (N_train,); None when the file has no such label."""
        rows = self.split_indices("train")
        with open_dataset(self.path, prepare_hint=self.prepare_hint) as ds:
            labels = ds.labels
        return None if name not in labels else np.asarray(labels[name])[rows]

    def split_variant_evals(self, name: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Re-meshed spectra of split ``name``'s shapes, per variant (``variants/<v>``) that
        re-meshed any of them: ``v -> (evals (M, k) float64, positions (M,) int64)``, the
        first k eigenvalues of those variant rows and the position of each source shape in
        the split's rows (as :meth:`split_evals` / :meth:`split_shapes` order them). Reads no
        geometry."""
        rows = self.split_indices(name)
        position = {int(r): i for i, r in enumerate(rows)}
        out = {}
        with open_dataset(self.path, prepare_hint=self.prepare_hint) as ds:
            for variant in ds.variant_names:
                lam, source = ds.variant_evals(variant, self._k)
                keep = np.flatnonzero(np.isin(source, rows))
                if len(keep):
                    where = np.array([position[int(s)] for s in source[keep]], np.int64)
                    out[variant] = (lam[keep], where)
        return out

    def train_variant_evals(self) -> tuple[np.ndarray, np.ndarray]:
        """Every re-meshed spectrum of a training shape (:meth:`split_variant_evals` of
        "train", all variants in one array): (M, k) float64 and the positions (M,) in
        :meth:`train_evals`'s rows; M = 0 when the file re-meshed no training shape
        (variants usually hold test shapes only; on the leave-one-subject-out files the
        other folds' subjects train)."""
        parts = list(self.split_variant_evals("train").values())
        evals = [np.zeros((0, self._k))] + [lam for lam, _ in parts]
        where = [np.zeros(0, np.int64)] + [pos for _, pos in parts]
        return np.concatenate(evals), np.concatenate(where)

    def split_evals(self, name: str) -> np.ndarray:
        """(N_split, k) float64 λ1..λk of split ``name``'s shapes."""
        return self._evals64[self.split_indices(name)]

    def file_vertices(self, rows) -> np.ndarray | None:
        """(len(rows), n, d) float32 mesh vertices of file ``rows`` (any mode), or None when
        the shapes do not share one connectivity."""
        self._require_setup()
        if not isinstance(self._vertices, np.ndarray):
            return None
        return self._vertices[np.asarray(rows, dtype=np.int64)]

    def split_shapes(self, name: str) -> np.ndarray:
        """Split ``name``'s shapes as the model sees them (see :meth:`train_shapes`)."""
        rows = self.split_indices(name)
        if self.mode == "mesh":
            return self._vertices[rows]
        ds = self._datasets[name]
        return np.stack([ds.points(int(r)) for r in rows]).astype(np.float32)

    @property
    def variants(self) -> dict[str, VariantData]:
        """Resolution variants (name -> VariantData with the first k eigenvalues)."""
        if self._variants is None:
            if self.fold is not None:
                self._require_setup()  # the fold's test rows
            test = (
                self._splits.get("test", np.zeros(0, np.int64)) if self.fold is not None else None
            )
            with open_dataset(self.path, prepare_hint=self.prepare_hint) as ds:
                self._variants = {}
                for name in ds.variant_names:
                    v = ds.variant(name, self._k)
                    keep = (
                        np.arange(len(v.source_index))
                        if self.fold is None
                        else np.flatnonzero(np.isin(v.source_index, test))
                    )
                    self._variants[name] = VariantData(
                        [v.vertices[i] for i in keep],
                        [v.faces[i].astype(np.int64) for i in keep],
                        v.evals[keep],
                        v.source_index[keep],
                    )
        return self._variants

    # -- loaders -----------------------------------------------------------------------------
    def _loader(self, name: str, train: bool) -> DataLoader | list:
        self._require_setup()
        if name not in self._datasets:
            return []
        dataset = self._datasets[name]
        sampler = EpochSampler(
            len(dataset),
            shuffle=train,
            seed=self.seed,
            with_epoch=train and self.mode == "points" and self.resample_points,
        )
        return DataLoader(
            dataset,
            batch_size=self.batch_size,
            sampler=sampler,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
            # Batch norm cannot train on a batch of one shape: when the last training batch
            # would hold a single shape, drop it (the shuffle moves a different one each epoch).
            drop_last=train and len(dataset) % self.batch_size == 1,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", train=True)

    def val_dataloader(self) -> DataLoader | list:
        """Validation loader; an empty list (validation skipped, logged) without a val split."""
        return self._loader("val", train=False)

    def test_dataloader(self) -> DataLoader | list:
        """Test loader; an empty list (testing skipped, logged) without a test split."""
        return self._loader("test", train=False)


def read_fold(path: str | os.PathLike, fold: int) -> tuple[dict[str, np.ndarray], dict]:
    """Fold ``fold`` of a leave-one-subject-out file: ({split: ascending rows}, info).

    ``folds/split`` (F, N) holds each fold's assignment as codes of its ``names`` attribute
    (rows named ``"unused"`` are in no split); ``info`` has ``fold``, ``n_folds``,
    ``test_identity`` and ``val_identity`` (from ``folds/test_identity`` /
    ``folds/val_identity``, when stored) and the file's ``rule``.
    """
    import h5py

    with h5py.File(path, "r") as f:
        if "folds" not in f or "split" not in f["folds"]:
            raise InputError(
                f"{path}: data.fold={fold} but the file stores no folds (field 'folds/split'); "
                "drop data.fold, or prepare a fold file, e.g. `python data_prep/ict_facekit.py "
                "... --protocol sequences --folds 6` (data=ict_coma_folds)."
            )
        g = f["folds"]
        n_folds = int(g["split"].shape[0])
        if not 0 <= fold < n_folds:
            raise InputError(
                f"{path}: data.fold={fold} is out of range: the file stores {n_folds} folds "
                f"(0 … {n_folds - 1})."
            )
        codes = g["split"][fold]
        names = json.loads(g["split"].attrs["names"])
        info = {"fold": int(fold), "n_folds": n_folds, "rule": str(g.attrs.get("rule", ""))}
        for key in ("test_identity", "val_identity"):
            info[key] = int(g[key][fold]) if key in g else None
    splits = {
        name: np.flatnonzero(codes == i).astype(np.int64)
        for i, name in enumerate(names)
        if name != "unused" and np.any(codes == i)
    }
    return splits, info
