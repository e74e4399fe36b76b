"""Closed-form ridge regression, the linear map every learnt spectrum → shape model must beat.

For features ``F`` (N, p) and targets ``Y`` (N, q) the features are standardised
(``A = (F − μ) / σ``, population σ; a constant column keeps σ = 1) and the targets centred
(``Y − Ȳ``; the intercept is not penalised). The coefficients minimise

    Σ_i ‖a_i W − (y_i − Ȳ)‖² + w ‖W‖²_F,
    W = (AᵀA + w I)⁻¹ Aᵀ (Y − Ȳ) = V diag(s / (s² + w)) Uᵀ (Y − Ȳ)

with ``A = U diag(s) Vᵀ``: one SVD serves every weight ``w`` of a grid, and ``w = 0`` is least
squares (exact with full column rank). Weights are given relative to N (``w = N · r``), so a
choice transfers between data sets of different sizes.

Used by the ridge baseline (:mod:`spec2shape.evaluation.baselines`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spec2shape.errors import InputError

__all__ = ["RIDGE_WEIGHTS", "RidgeDesign", "ridge_design"]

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

    def coef(self, weight: float) -> np.ndarray:
        """``W`` (p, q) for the absolute weight ``w >= 0``."""
        # (AᵀA + w I)⁻¹ Aᵀ Y = V diag(s / (s² + w)) Uᵀ Y, exact also for w = 0 with full rank.
        return self.vt.T @ ((self.sv / (self.sv**2 + weight))[:, None] * self.uty)

    def predict(self, features: np.ndarray, weight: float) -> np.ndarray:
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
