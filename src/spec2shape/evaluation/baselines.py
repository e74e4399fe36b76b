"""Baselines of shape from spectrum and spectrum from shape.

* **NN in spectrum space** (Table 1 row "NN"): for a query spectrum λ, return the training
  shape whose first ``k`` eigenvalues are closest to λ in the Euclidean norm; its vertices are
  the baseline's shape-from-spectrum answer.
* **NN in latent space** (Fig. 11 "NN"): for a query shape, return the training shape whose
  latent code ``E(X)`` is closest; its (ground-truth) spectrum is the baseline's estimate.

Both are exact brute-force searches (``torch.cdist`` in float64, in query chunks so memory stays
``O(chunk · N)``); ties resolve to the lowest training index.

* **Ridge regression λ → X** (not in the paper; the linear map a learnt method must beat):
  vertices as an affine function of the standardised eigenvalues, ridge weight chosen on the
  validation split (:func:`select_ridge`).
* **Mean shape**: the training mean shape for every query (the constant predictor).

:class:`ShapeFromSpectrumBaselines` fits the three shape-from-spectrum baselines (mean shape,
NN, ridge) on a datamodule's splits; Table 1 (``ShapeFromSpectrumTable``), the closing lines
of training and ``src/eval.py`` (``evaluation.summary``) and the validation curves' baselines
(``HeadlineBaselines``) all answer with it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import torch

from spec2shape.baselines.ridge import RIDGE_WEIGHTS, ridge_design
from spec2shape.errors import InputError

__all__ = [
    "nearest_neighbor_indices",
    "nearest_neighbor_spectrum",
    "nearest_neighbor_latent",
    "RidgeShapeFromSpectrum",
    "RIDGE_WEIGHTS",
    "fit_ridge",
    "select_ridge",
    "BASELINE_LABELS",
    "INDEPENDENT_CLOUD_SEED",
    "ShapeFromSpectrumBaselines",
    "independent_cloud_subset",
]

log = logging.getLogger(__name__)

# Query rows per cdist call: 4096 × N float64 distances, e.g. 4096 × 20k = 640 MB at worst.
_CHUNK = 4096


def _as_matrix(x, name: str) -> torch.Tensor:
    t = x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x))
    if t.ndim != 2:
        raise InputError(
            f"{name}: expected a 2-D array (rows, features), got shape {tuple(t.shape)}."
        )
    t = t.detach().to(dtype=torch.float64)
    if not bool(torch.isfinite(t).all()):
        rows = torch.nonzero(~torch.isfinite(t).all(dim=1)).flatten()[:10].tolist()
        raise InputError(f"{name}: rows {rows} contain NaN/inf; fill or drop them first.")
    return t


def nearest_neighbor_indices(reference, query, *, what: str = "features") -> torch.Tensor:
    """Index of the nearest reference row (Euclidean) for every query row.

    Parameters
    ----------
    reference : array_like or Tensor, shape (N, D)
        Candidate rows (e.g. the training set).
    query : array_like or Tensor, shape (Q, D)
        Rows to look up.
    what : str
        Name of the feature used in error messages.

    Returns
    -------
    Tensor, int64, shape (Q,)
        ``argmin_j ‖query[q] − reference[j]‖₂``, on ``query``'s device (CPU for arrays).

    Raises
    ------
    ValueError
        Wrong dimensionality, empty reference, mismatched feature sizes, NaN/inf entries.
    """
    ref = _as_matrix(reference, f"nearest neighbour: reference {what}")
    qry = _as_matrix(query, f"nearest neighbour: query {what}")
    if ref.shape[0] == 0:
        raise InputError(f"nearest neighbour: the reference {what} set is empty.")
    if ref.shape[1] != qry.shape[1]:
        raise InputError(
            f"nearest neighbour: reference {what} have {ref.shape[1]} columns but queries have "
            f"{qry.shape[1]}; both must use the same k / latent size."
        )
    ref = ref.to(qry.device)
    out = torch.empty(qry.shape[0], dtype=torch.int64, device=qry.device)
    for start in range(0, qry.shape[0], _CHUNK):
        block = qry[start : start + _CHUNK]
        # The matrix-multiplication shortcut ‖a‖²+‖b‖²−2ab loses digits for nearby points;
        # the direct difference keeps the search exact.
        dist = torch.cdist(block, ref, compute_mode="donot_use_mm_for_euclid_dist")
        out[start : start + block.shape[0]] = dist.argmin(dim=1)
    return out


def nearest_neighbor_spectrum(train_evals, query_evals) -> torch.Tensor:
    """Training shape whose spectrum is closest to each query spectrum (Table 1 "NN").

    Parameters
    ----------
    train_evals : array_like or Tensor, float, shape (N, k)
        λ_1..λ_k of the training shapes.
    query_evals : array_like or Tensor, float, shape (Q, k)
        λ_1..λ_k of the queries (e.g. spectra of decimated test meshes).

    Returns
    -------
    Tensor, int64, shape (Q,)
        Row indices into ``train_evals``.
    """
    return nearest_neighbor_indices(train_evals, query_evals, what="spectra")


def nearest_neighbor_latent(train_latents, query_latents) -> torch.Tensor:
    """Training shape whose latent code is closest to each query code (Fig. 11 "NN").

    Parameters
    ----------
    train_latents : array_like or Tensor, float, shape (N, z)
        ``E(X)`` of the training shapes.
    query_latents : array_like or Tensor, float, shape (Q, z)
        ``E(X)`` of the queries.

    Returns
    -------
    Tensor, int64, shape (Q,)
        Row indices into ``train_latents``.
    """
    return nearest_neighbor_indices(train_latents, query_latents, what="latent codes")


@dataclass
class RidgeShapeFromSpectrum:
    """An affine map λ1..λk → vertices: ``X̂ = X̄ + ((λ − μ) / σ) W``.

    Attributes
    ----------
    evals_mean, evals_std : ndarray, float64, shape (k,)
        Training mean and (population) standard deviation of each eigenvalue.
    shape_mean : ndarray, float64, shape (n, d)
        Training mean shape (the intercept, not penalised).
    coef : ndarray, float64, shape (k, n·d)
        ``W``, minimiser of ``Σ_i ‖a_i W − (x_i − X̄)‖² + weight · ‖W‖²_F`` over the training
        rows (``a_i`` the standardised spectrum).
    weight : float
        The ridge weight (absolute, in the same units as the squared residuals' sum).
    val_errors : dict of float to float
        Relative weight ``weight / N`` → validation error, when chosen by :func:`select_ridge`.
    """

    evals_mean: np.ndarray
    evals_std: np.ndarray
    shape_mean: np.ndarray
    coef: np.ndarray
    weight: float
    val_errors: dict[float, float] = field(default_factory=dict)

    def predict(self, evals) -> np.ndarray:
        """Shapes for spectra: ``(Q, k)`` → ``(Q, n, d)`` float64, in the training units."""
        a = (_as_matrix(evals, "ridge: query spectra").numpy() - self.evals_mean) / self.evals_std
        if a.shape[1] != self.coef.shape[0]:
            raise InputError(
                f"ridge: the map was fitted on {self.coef.shape[0]} eigenvalues, the queries "
                f"have {a.shape[1]}."
            )
        return self.shape_mean + (a @ self.coef).reshape(len(a), *self.shape_mean.shape)


def _shape_design(train_evals, train_shapes):
    """The ridge design of spectra (N, k) → flattened shapes (N, n, d), and the mean shape."""
    lam = _as_matrix(train_evals, "ridge: training spectra").numpy()
    x = np.asarray(train_shapes, dtype=np.float64)
    if x.ndim != 3 or x.shape[0] != lam.shape[0] or lam.shape[0] < 2:
        raise InputError(
            f"ridge: need (N >= 2, k) spectra and (N, n, d) shapes of the same N, got "
            f"{lam.shape} and {x.shape}."
        )
    return ridge_design(lam, x.reshape(len(x), -1)), x.mean(axis=0)


def fit_ridge(train_evals, train_shapes, weight: float) -> RidgeShapeFromSpectrum:
    """Ridge regression from the standardised spectrum to the vertices (closed form).

    Parameters
    ----------
    train_evals : array_like, shape (N, k)
    train_shapes : array_like, shape (N, n, d)
    weight : float
        Absolute ridge weight ``w >= 0`` (``w = 0``: least squares; needs rank k).

    Returns
    -------
    RidgeShapeFromSpectrum
    """
    if weight < 0:
        raise InputError(f"ridge: the weight must be >= 0, got {weight}.")
    design, shape_mean = _shape_design(train_evals, train_shapes)
    coef = design.coef(float(weight))
    return RidgeShapeFromSpectrum(design.mean, design.std, shape_mean, coef, float(weight))


def select_ridge(
    train_evals, train_shapes, val_evals, val_shapes, weights=RIDGE_WEIGHTS
) -> RidgeShapeFromSpectrum:
    """:func:`fit_ridge` with the weight ``N · w`` (``w`` in ``weights``) of the smallest
    validation error, the mean over validation shapes of the mean squared vertex distance.

    Parameters
    ----------
    train_evals, train_shapes : array_like, shapes (N, k), (N, n, d)
    val_evals, val_shapes : array_like, shapes (V, k), (V, n, d)
    weights : sequence of float
        Relative weights tried (default :data:`RIDGE_WEIGHTS`); ties go to the larger weight.

    Returns
    -------
    RidgeShapeFromSpectrum
        With ``val_errors`` filled in; a choice at either end of the grid is logged.
    """
    design, shape_mean = _shape_design(train_evals, train_shapes)
    n_train = design.n_rows
    a_val = design.standardise(_as_matrix(val_evals, "ridge: validation spectra").numpy())
    x_val = np.asarray(val_shapes, dtype=np.float64)
    if x_val.shape[1:] != shape_mean.shape or len(x_val) != len(a_val) or len(a_val) == 0:
        raise InputError(
            f"ridge: validation shapes {x_val.shape} and spectra {a_val.shape} do not match "
            f"the training shapes (·, {shape_mean.shape})."
        )
    target = (x_val - shape_mean).reshape(len(x_val), -1)
    grid = sorted(float(w) for w in weights)
    errors = {}
    for w in grid:
        residual = a_val @ design.coef(n_train * w) - target
        per_vertex = (residual.reshape(x_val.shape) ** 2).sum(axis=-1).mean(axis=-1)
        errors[w] = float(per_vertex.mean())
    best = min(reversed(grid), key=lambda w: errors[w])
    if best in (grid[0], grid[-1]) and len(grid) > 1:
        log.warning("ridge: the validation choice %g·N is at the end of the grid", best)
    coef = design.coef(n_train * best)
    return RidgeShapeFromSpectrum(design.mean, design.std, shape_mean, coef, n_train * best, errors)


# Seed (with the datamodule's) of the baselines' independent vertex clouds in points mode.
INDEPENDENT_CLOUD_SEED = 20

# Row → label of the shape-from-spectrum baselines, in the order they are printed.
BASELINE_LABELS = {
    "mean_shape": "training mean shape",
    "nn_spectrum": "NN by spectrum",
    "ridge": "ridge λ → X",
}


def independent_cloud_subset(datamodule) -> np.ndarray | None:
    """Points mode: the vertex indices of the baselines' clouds, drawn independently of the
    model's clouds (same size, seed ``(INDEPENDENT_CLOUD_SEED, datamodule.seed)``), or None
    in mesh mode or when the file's shapes share no vertex order.

    Answering a test cloud with a training cloud on the *same* vertex subset would score the
    baselines below the sampling floor that a decoder's points cannot escape (the Chamfer
    distance of two clouds of one shape on different subsets)."""
    if getattr(datamodule, "mode", "mesh") != "points":
        return None
    probe = datamodule.file_vertices([0]) if hasattr(datamodule, "file_vertices") else None
    n_points = datamodule.n_points
    if probe is None or n_points is None or n_points > probe.shape[1]:
        return None
    rng = np.random.default_rng((INDEPENDENT_CLOUD_SEED, int(getattr(datamodule, "seed", 0))))
    return np.sort(rng.choice(probe.shape[1], int(n_points), replace=False))


@dataclass
class ShapeFromSpectrumBaselines:
    """Shape from spectrum without learning: Table 1's baselines in one place.

    Rows (:attr:`rows`): ``mean_shape`` (the training mean shape for every query),
    ``nn_spectrum`` (the training shape whose spectrum is nearest,
    :func:`nearest_neighbor_spectrum`) and ``ridge`` (:func:`select_ridge`, fitted on the
    training split with the weight chosen on the validation split; None without one).

    Attributes
    ----------
    train_evals : ndarray, float64, shape (N, k)
    train_shapes : Tensor, shape (N, n, d)
        The shapes the baselines answer with.
    mean_shape : Tensor, float64, shape (n, d)
    ridge : RidgeShapeFromSpectrum or None
    cloud_index : ndarray or None
        Points mode: the independent vertex subset the answers are drawn on
        (:func:`independent_cloud_subset`); None when they are the model's own shapes.
    """

    train_evals: np.ndarray
    train_shapes: torch.Tensor
    mean_shape: torch.Tensor
    ridge: RidgeShapeFromSpectrum | None = None
    cloud_index: np.ndarray | None = None

    @classmethod
    def fit(
        cls, train_evals, train_shapes, val_evals=None, val_shapes=None, cloud_index=None
    ) -> ShapeFromSpectrumBaselines:
        """Fit on the training split (ridge only with a non-empty validation split)."""
        lam = _as_matrix(train_evals, "baselines: training spectra").numpy()
        shapes = torch.as_tensor(np.asarray(train_shapes))
        if shapes.ndim != 3 or len(shapes) != len(lam) or len(lam) == 0:
            raise InputError(
                f"baselines: need (N >= 1, k) spectra and (N, n, d) shapes of the same N, got "
                f"{lam.shape} and {tuple(shapes.shape)}."
            )
        ridge = None
        if val_evals is not None and len(val_evals) and len(lam) >= 2:
            ridge = select_ridge(lam, shapes.numpy(), val_evals, val_shapes)
        return cls(lam, shapes, shapes.double().mean(dim=0), ridge, cloud_index)

    @classmethod
    def from_datamodule(cls, datamodule) -> ShapeFromSpectrumBaselines:
        """Fit on a :class:`~spec2shape.data.datamodules.SpectralDataModule`'s training split,
        answering with its shapes as the model sees them (mesh mode) or with the independent
        clouds of :func:`independent_cloud_subset` (points mode, vertex order shared)."""
        cloud_index = independent_cloud_subset(datamodule)

        def shapes_of(split: str) -> np.ndarray:
            if cloud_index is None:
                return datamodule.split_shapes(split)
            rows = datamodule.split_indices(split)
            return datamodule.file_vertices(rows)[:, cloud_index]

        try:
            val_evals, val_shapes = datamodule.split_evals("val"), shapes_of("val")
        except (AttributeError, ValueError):
            val_evals = val_shapes = None
        if val_evals is None or len(val_evals) == 0:
            log.warning("no validation split: no ridge λ → X baseline (its weight is chosen there)")
        return cls.fit(
            datamodule.train_evals(), shapes_of("train"), val_evals, val_shapes, cloud_index
        )

    @property
    def rows(self) -> tuple[str, ...]:
        """The baselines available, in :data:`BASELINE_LABELS` order."""
        return tuple(r for r in BASELINE_LABELS if r != "ridge" or self.ridge is not None)

    def predict(self, evals) -> dict[str, torch.Tensor]:
        """Row → answers ``(Q, n, d)`` (CPU; ``mean_shape`` an expanded view) for spectra
        ``(Q, k)``."""
        if isinstance(evals, torch.Tensor):
            evals = evals.detach().cpu()
        q = _as_matrix(evals, "baselines: query spectra")
        out = {
            "mean_shape": self.mean_shape.expand(len(q), *self.mean_shape.shape),
            "nn_spectrum": self.train_shapes[nearest_neighbor_spectrum(self.train_evals, q)],
        }
        if self.ridge is not None:
            out["ridge"] = torch.as_tensor(self.ridge.predict(q))
        return out
