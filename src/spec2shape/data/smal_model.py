"""The SMAL skinning model stored in a dataset file (``smal_model/`` group).

Every SMAL shape is ``x_i = LBS(β_i, r_i)`` (:mod:`spec2shape.geometry.skinning`) with its
shape coefficients ``factors/betas`` (N, b) and joint rotations ``factors/pose`` (N, J, 3),
which the file already holds. Storing the model arrays beside them makes the file
self-contained for the SMAL parametric latent (``models.components.smal``: the latent is
``z = [β, vec(r)]``, the fixed model the decoder), without the registration-only pickle at
training time.

Layout (``docs/dataset_format.md``), all float64 except ``parents``:
``smal_model/v_template`` (n, 3), ``smal_model/shapedirs`` (n, 3, n_betas),
``smal_model/posedirs`` (n, 3, 9 (J − 1)) when the model has pose correctives,
``smal_model/J_regressor`` (J, n) dense, ``smal_model/weights`` (n, J),
``smal_model/parents`` (J,) int64 (−1: root); attributes ``factor_names`` (JSON
``["betas", "pose"]``), ``source`` (the model file it was read from). The mesh faces are the
file's ``faces``. :func:`write_smal_model` checks that the model reproduces the file's
shapes from their stored factors, so a group from another model file cannot be stored.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from spec2shape.errors import InputError
from spec2shape.geometry.smal import SMALModel, lbs

__all__ = ["GROUP", "FACTOR_NAMES", "StoredSMAL", "has_smal_model", "read_smal_model"]
__all__ += ["write_smal_model"]

GROUP = "smal_model"
FACTOR_NAMES = ("betas", "pose")
_ARRAYS = ("v_template", "shapedirs", "J_regressor", "weights", "parents")
# Stored float32 vertices against the float64 model: relative rounding plus margin.
_CHECK_RTOL = 1e-5


@dataclass
class StoredSMAL:
    """The stored SMAL model and the parameters of the file's shapes.

    Attributes
    ----------
    model : SMALModel
    betas : ndarray, float64, shape (N, b)
    pose : ndarray, float64, shape (N, J, 3)
        Row i holds the parameters of file row i.
    """

    model: SMALModel
    betas: np.ndarray
    pose: np.ndarray

    @property
    def n_betas(self) -> int:
        """b, the number of shape coefficients the file's shapes use (<= model.n_betas)."""
        return int(self.betas.shape[1])

    @property
    def latent_dim(self) -> int:
        """b + 3 J: the size of the latent ``[β, vec(r)]``."""
        return self.n_betas + 3 * self.model.n_joints


def has_smal_model(path: str | os.PathLike) -> bool:
    """Whether the dataset file holds a ``smal_model/`` group."""
    with h5py.File(path, "r") as f:
        return GROUP in f


def write_smal_model(path: str | os.PathLike, model: SMALModel, source: str, check_rows=3):
    """Add the ``smal_model/`` group to a written SMAL dataset file.

    Parameters
    ----------
    path : path-like
        A dataset file with ``factors/betas`` (N, b) and ``factors/pose`` (N, J, 3).
    model : SMALModel
        The model the file's shapes were posed with.
    source : str
        Where the model was read from (provenance attribute).
    check_rows : int
        This many rows (first, last and between) are re-posed from their factors and must
        match the stored vertices (relative tolerance 1e-5 of the shape's extent).

    Raises
    ------
    ValueError
        Missing factors, or a model that does not reproduce the file's shapes.
    """
    with h5py.File(path, "r+") as f:
        for name in FACTOR_NAMES:
            if f"factors/{name}" not in f:
                raise InputError(
                    f"{path}: field 'factors/{name}' missing; the SMAL model can only be "
                    "stored in a file made by data_prep/smal.py."
                )
        betas, pose = f["factors/betas"][()], f["factors/pose"][()]
        rows = np.unique(np.linspace(0, len(betas) - 1, max(1, check_rows)).astype(int))
        for i in rows:
            stored = f["vertices"][i].astype(np.float64)
            posed = lbs(model, betas[i], pose[i])
            extent = np.ptp(stored, axis=0).max()
            if posed.shape != stored.shape or np.abs(posed - stored).max() > _CHECK_RTOL * extent:
                raise InputError(
                    f"{path}: the SMAL model from {source} does not reproduce row {i} from its "
                    "factors/betas and factors/pose; store the model the file was made with."
                )
        if GROUP in f:
            del f[GROUP]
        group = f.create_group(GROUP)
        for name in _ARRAYS:
            group.create_dataset(name, data=getattr(model, name))
        if model.posedirs is not None:
            group.create_dataset("posedirs", data=model.posedirs, chunks=True)
        group.attrs["factor_names"] = json.dumps(list(FACTOR_NAMES))
        group.attrs["source"] = str(source)


def read_smal_model(path: str | os.PathLike) -> StoredSMAL:
    """Read the stored SMAL model and the per-shape parameters of a dataset file.

    Raises
    ------
    ValueError
        The file has no (or an inconsistent) ``smal_model/`` group; the message names the
        file, the field and the fix.
    """
    path = Path(path)
    fix = (
        "re-run data_prep/smal.py with the same --model/--data/--out: an existing file gets "
        "the model group added (its shapes and spectra are kept); or choose model=pca"
    )
    with h5py.File(path, "r") as f:
        missing = [f"{GROUP}/{n}" for n in _ARRAYS if GROUP not in f or n not in f[GROUP]]
        missing += [f"factors/{n}" for n in FACTOR_NAMES if f"factors/{n}" not in f]
        if missing:
            raise InputError(
                f"{path}: field(s) {missing} missing (the SMAL latent needs the stored "
                f"skinning model '{GROUP}' and every shape's factors/betas, factors/pose); {fix}."
            )
        group = f[GROUP]
        arrays = {name: group[name][()] for name in _ARRAYS}
        posedirs = group["posedirs"][()] if "posedirs" in group else None
        faces = f["faces"][()] if "faces" in f else np.zeros((0, 3), np.int64)
        betas = np.asarray(f["factors/betas"][()], dtype=np.float64)
        pose = np.asarray(f["factors/pose"][()], dtype=np.float64)
    model = SMALModel(
        v_template=arrays["v_template"],
        faces=np.asarray(faces, dtype=np.int64),
        shapedirs=arrays["shapedirs"],
        posedirs=posedirs,
        J_regressor=arrays["J_regressor"],
        weights=arrays["weights"],
        parents=np.asarray(arrays["parents"], dtype=np.int64),
    )
    J, n = model.n_joints, model.v_template.shape[0]
    if (
        betas.ndim != 2
        or betas.shape[1] > model.n_betas
        or pose.shape != (len(betas), J, 3)
        or model.weights.shape != (n, J)
    ):
        raise InputError(
            f"{path}: '{GROUP}' ({n} vertices, {J} joints, {model.n_betas} shape directions) "
            f"does not fit factors/betas {betas.shape} and factors/pose {pose.shape}; {fix}."
        )
    return StoredSMAL(model, betas, pose)
