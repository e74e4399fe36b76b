"""The generative linear shape model stored in a dataset file (``linear_model/`` group).

Some sources are linear models themselves: every ICT-FaceKit shape is

    x_i = m + Σ_c w_ic M_c,      w_i = concat(factors[f][i] for f in factor_names),

with ``m`` the neutral face and ``M_c`` the identity and expression modes. Storing ``m`` and
``M`` on the dataset's template (beside the per-shape coefficients ``factors/*`` that the
file already holds) lets a model use the coefficient space as its latent space (the
authors' IJCV 2021 extension: π maps spectra to model coefficients, the fixed model is the
decoder) and lets π be supervised on the true coefficients.

Layout (``docs/dataset_format.md``): ``linear_model/mean`` (n, d) float64,
``linear_model/modes`` (c, n, d) float64 and the attribute ``factor_names`` (JSON list of
``factors/`` fields whose columns, concatenated in that order, are the c coefficients).
Float64 so that ``m + wM`` reproduces the stored float32 vertices to float32 rounding.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from spec2shape.errors import InputError

__all__ = ["LinearModel", "read_linear_model", "write_linear_model", "GROUP"]

GROUP = "linear_model"


@dataclass
class LinearModel:
    """A stored linear shape model and the coefficients of the file's shapes.

    Attributes
    ----------
    mean : ndarray, float64, shape (n, d)
    modes : ndarray, float64, shape (c, n, d)
    coefficients : ndarray, float64, shape (N, c)
        Row i holds the coefficients of file row i.
    factor_names : list of str
        The ``factors/`` fields the coefficients are made of, in order.
    """

    mean: np.ndarray
    modes: np.ndarray
    coefficients: np.ndarray
    factor_names: list[str]

    @property
    def size(self) -> int:
        return int(self.modes.shape[0])

    def shapes(self, coefficients) -> np.ndarray:
        """``m + Σ_c w_c M_c`` for (N, c) coefficients → (N, n, d) float64."""
        w = np.atleast_2d(np.asarray(coefficients, dtype=np.float64))
        return self.mean + np.einsum("bc,cnd->bnd", w, self.modes)


def write_linear_model(path: str | os.PathLike, mean, modes, factor_names) -> None:
    """Add the ``linear_model/`` group to a written dataset file.

    Parameters
    ----------
    path : path-like
        A dataset file with ``factors/<name>`` for every name in ``factor_names``.
    mean : array_like, shape (n, d)
    modes : array_like, shape (c, n, d)
    factor_names : sequence of str
        Their columns, concatenated, must number c.
    """
    mean = np.asarray(mean, dtype=np.float64)
    modes = np.asarray(modes, dtype=np.float64)
    if mean.ndim != 2 or modes.ndim != 3 or modes.shape[1:] != mean.shape:
        raise InputError(
            f"linear model: mean must be (n, d) and modes (c, n, d), got {mean.shape} and "
            f"{modes.shape}."
        )
    with h5py.File(path, "r+") as f:
        widths = []
        for name in factor_names:
            if f"factors/{name}" not in f:
                raise InputError(f"{path}: linear model coefficients factors/{name} missing.")
            ds = f[f"factors/{name}"]
            widths.append(1 if ds.ndim == 1 else int(np.prod(ds.shape[1:])))
        if sum(widths) != modes.shape[0]:
            raise InputError(
                f"{path}: factors {list(factor_names)} hold {sum(widths)} coefficients per "
                f"shape but the linear model has {modes.shape[0]} modes."
            )
        if GROUP in f:
            del f[GROUP]
        group = f.create_group(GROUP)
        group.create_dataset("mean", data=mean)
        group.create_dataset("modes", data=modes, chunks=True)
        group.attrs["factor_names"] = json.dumps(list(factor_names))


def read_linear_model(path: str | os.PathLike, hint: str | None = None) -> LinearModel:
    """Read the stored linear model and the per-shape coefficients of a dataset file.

    Parameters
    ----------
    path : path-like
    hint : str, optional
        How to make a file that has one (quoted in the error).

    Raises
    ------
    ValueError
        The file has no (or an inconsistent) ``linear_model/`` group; the message names
        the file, the field and the fix.
    """
    path = Path(path)
    fix = hint or (
        "prepare the file with a source that stores its generative model (ICT-FaceKit: "
        "data_prep/ict_facekit.py, re-run with --overwrite for files made before it stored "
        "one), or choose the PCA latent (model=pca)"
    )
    with h5py.File(path, "r") as f:
        if GROUP not in f or "mean" not in f[GROUP] or "modes" not in f[GROUP]:
            raise InputError(
                f"{path}: field '{GROUP}' (the generative linear model: mean, modes and the "
                f"coefficients' factor_names) is missing; {fix}."
            )
        group = f[GROUP]
        mean, modes = group["mean"][()], group["modes"][()]
        names = json.loads(group.attrs.get("factor_names", "[]"))
        n_shapes = f["vertices"].shape[0] if "vertices" in f else None
        blocks = []
        for name in names:
            key = f"factors/{name}"
            if key not in f:
                raise InputError(
                    f"{path}: field '{key}' (coefficients of the stored linear model) is "
                    f"missing; {fix}."
                )
            values = np.asarray(f[key][()], dtype=np.float64)
            blocks.append(values.reshape(values.shape[0], -1))
    coefficients = np.concatenate(blocks, axis=1) if blocks else np.zeros((n_shapes or 0, 0))
    if coefficients.shape[1] != modes.shape[0] or (
        n_shapes is not None and coefficients.shape[0] != n_shapes
    ):
        raise InputError(
            f"{path}: '{GROUP}' has {modes.shape[0]} modes but factors {names} give "
            f"coefficients of shape {coefficients.shape} for {n_shapes} shapes; {fix}."
        )
    return LinearModel(mean, modes, coefficients, list(names))
