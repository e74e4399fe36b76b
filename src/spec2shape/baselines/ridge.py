"""Closed-form ridge regression, the linear map every learnt spectrum → shape model must beat.

For features ``F`` (N, p) and targets ``Y`` (N, q) the features are standardised
(``A = (F − μ) / σ``, population σ; a constant column keeps σ = 1) and the targets centred
(``Y − Ȳ``; the intercept is not penalised). The coefficients minimise

    Σ_i ‖a_i W − (y_i − Ȳ)‖² + w ‖W‖²_F,
    W = (AᵀA + w I)⁻¹ Aᵀ (Y − Ȳ) = V diag(s / (s² + w)) Uᵀ (Y − Ȳ)

with ``A = U diag(s) Vᵀ``: one SVD serves every weight ``w`` of a grid, and ``w = 0`` is least
squares (exact with full column rank). Weights are given relative to N (``w = N · r``), so a
choice transfers between data sets of different sizes.

:func:`select_weight_grouped` chooses ``r`` by leave-one-group-out cross-validation (groups:
e.g. the identities of a face data set, so that the weight is the one that generalises to an
unseen identity, not to unseen frames of seen identities; without groups, K random folds).
The targets' columns decouple (``W``'s column j depends on ``Y``'s column j only), so each
column may take its own weight, ``w_j`` (:func:`select_weight_per_target`, the same CV per
column; :meth:`RidgeDesign.coef` takes a vector).
Used by the ridge baseline (:mod:`spec2shape.evaluation.baselines`) and by the ridge part of
π in the recommended model (:mod:`spec2shape.models.components.ridge_map`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spec2shape.errors import InputError

__all__ = [
    "RIDGE_WEIGHTS",
    "RidgeDesign",
    "ridge_design",
    "select_weight_grouped",
    "select_weight_per_target",
]

# Weights tried, relative to the number of training rows N (the penalty is w · ‖W‖² against a
# sum over N rows): w = N · 10^a, a = −8, −7.5, ..., 2.
RIDGE_WEIGHTS = tuple(float(10.0**a) for a in np.arange(-8.0, 2.01, 0.5))


@dataclass(frozen=True)
class RidgeDesign:
    """The SVD of a standardised design and the centred targets, for any ridge weight.

    Attributes
    ----------
    mean, std : ndarray, shape (p,)
        Feature standardisation.
    target_mean : ndarray, shape (q,)
        The intercept Ȳ.
    uty, sv, vt : ndarray
        ``Uᵀ (Y − Ȳ)`` (r, q), ``s`` (r,), ``Vᵀ`` (r, p) with r = min(N, p).
    n_rows : int
        N.
    """

    mean: np.ndarray
    std: np.ndarray
    target_mean: np.ndarray
    uty: np.ndarray
    sv: np.ndarray
    vt: np.ndarray
    n_rows: int

    def standardise(self, features: np.ndarray) -> np.ndarray:
        """``(F − μ) / σ`` for features ``(Q, p)``."""
        return (np.asarray(features, dtype=np.float64) - self.mean) / self.std

    def coef(self, weight: float | np.ndarray) -> np.ndarray:
        """``W`` (p, q) for the absolute weight ``w >= 0``, or one weight per target column
        (a (q,) array)."""
        # (AᵀA + w I)⁻¹ Aᵀ Y = V diag(s / (s² + w)) Uᵀ Y, exact also for w = 0 with full rank;
        # column j of W involves column j of Uᵀ Y only, so w may differ per column.
        w = np.reshape(np.asarray(weight, dtype=np.float64), (1, -1))  # (1, 1) or (1, q)
        sv = self.sv[:, None]
        return self.vt.T @ (sv / (sv**2 + w) * self.uty)

    def predict(self, features: np.ndarray, weight: float | np.ndarray) -> np.ndarray:
        """``Ȳ + a W`` for features ``(Q, p)`` → ``(Q, q)``."""
        return self.target_mean + self.standardise(features) @ self.coef(weight)


def ridge_design(features: np.ndarray, targets: np.ndarray) -> RidgeDesign:
    """Standardise ``features`` (N, p), centre ``targets`` (N, q) and take the SVD.

    Raises
    ------
    InputError
        Fewer than 2 rows, mismatched rows, or non-finite values.
    """
    f = np.asarray(features, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    if f.ndim != 2 or y.ndim != 2 or len(f) != len(y) or len(f) < 2:
        raise InputError(
            f"ridge: need (N >= 2, p) features and (N, q) targets of the same N, got "
            f"{f.shape} and {y.shape}."
        )
    if not (np.isfinite(f).all() and np.isfinite(y).all()):
        raise InputError("ridge: the features or targets contain NaN/inf; fill or drop those rows.")
    mean, std = f.mean(axis=0), f.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    target_mean = y.mean(axis=0)
    u, sv, vt = np.linalg.svd((f - mean) / std, full_matrices=False)
    return RidgeDesign(mean, std, target_mean, u.T @ (y - target_mean), sv, vt, len(f))


def select_weight_grouped(
    features: np.ndarray,
    targets: np.ndarray,
    groups: np.ndarray | None = None,
    weights: Sequence[float] = RIDGE_WEIGHTS,
    n_folds: int = 5,
    seed: int = 0,
) -> tuple[float, dict[float, float]]:
    """The relative ridge weight of smallest cross-validated error.

    Each held-out group is predicted by a ridge map fitted (standardisation included) on the
    other rows; its error is the mean over its rows of ``‖ŷ − y‖²``, and the CV error of a
    weight is the mean over groups (every group counts once, whatever its size).

    Parameters
    ----------
    features, targets : ndarray, shapes (N, p), (N, q)
    groups : ndarray, shape (N,), optional
        Group label of each row (>= 2 distinct labels). None: ``n_folds`` random folds
        (``numpy.random.default_rng(seed)``).
    weights : sequence of float
        Relative weights r tried (absolute ``w = N_fit · r``); ties go to the larger.
    n_folds, seed : int
        The random folds when ``groups`` is None.

    Returns
    -------
    best : float
        The chosen relative weight.
    errors : dict of float to float
        r → CV error.
    """
    grid = sorted(float(w) for w in weights)
    per_column = _grouped_errors(features, targets, groups, grid, n_folds, seed)
    errors = {w: float(e.sum()) for w, e in zip(grid, per_column, strict=True)}
    return min(reversed(grid), key=lambda w: errors[w]), errors


def select_weight_per_target(
    features: np.ndarray,
    targets: np.ndarray,
    groups: np.ndarray | None = None,
    weights: Sequence[float] = RIDGE_WEIGHTS,
    n_folds: int = 5,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """One relative ridge weight per target column, each of smallest cross-validated error.

    The CV of :func:`select_weight_grouped` (same folds and parameters), column by column:
    the total error of the chosen weights is the sum of the columns' minima, never above
    the best single weight's.

    Returns
    -------
    best : ndarray, shape (q,)
        The chosen relative weight of each column (ties go to the larger).
    error : ndarray, shape (q,)
        Each column's CV error at its weight.
    """
    grid = sorted(float(w) for w in weights)
    per_column = _grouped_errors(features, targets, groups, grid, n_folds, seed)
    # argmin over the reversed grid: ties go to the larger weight, as in the single choice
    pick = len(grid) - 1 - np.argmin(per_column[::-1], axis=0)
    columns = np.arange(per_column.shape[1])
    return np.asarray(grid)[pick], per_column[pick, columns]


def _grouped_errors(features, targets, groups, grid, n_folds, seed) -> np.ndarray:
    """(len(grid), q): per weight and target column, the mean over held-out groups of the
    mean over the group's rows of the squared error."""
    f = np.asarray(features, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    if groups is None:
        if not 2 <= n_folds <= len(f):
            raise InputError(f"ridge CV: n_folds must lie in [2, N={len(f)}], got {n_folds}.")
        groups = np.random.default_rng(seed).permutation(np.arange(len(f)) % n_folds)
    groups = np.asarray(groups)
    if groups.shape != (len(f),):
        raise InputError(f"ridge CV: groups must have shape ({len(f)},), got {groups.shape}.")
    labels = np.unique(groups)
    if len(labels) < 2:
        raise InputError("ridge CV: need at least 2 distinct groups to hold one out.")
    sums = np.zeros((len(grid), y.shape[1]))
    for label in labels:
        out = groups == label
        design = ridge_design(f[~out], y[~out])
        a = design.standardise(f[out])
        for i, w in enumerate(grid):
            pred = design.target_mean + a @ design.coef(design.n_rows * w)
            sums[i] += ((pred - y[out]) ** 2).mean(axis=0)
    return sums / len(labels)
