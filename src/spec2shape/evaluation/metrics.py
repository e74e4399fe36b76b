"""Error measures of the paper, as plain functions and as distributed-safe torchmetrics.

Definitions (Marin et al. 2020; the authors' evaluation scripts compute exactly these):

* **Shape-from-spectrum error** (Tables 1 and 2). For a predicted shape ``X̂`` and its
  ground truth ``X`` in vertex correspondence (both ``(n, d)``),

      e(X̂, X) = (1/n) Σ_v ‖X̂_v − X_v‖²,

  the mean over vertices of the squared Euclidean distance, then averaged over the test shapes.
  The paper prints it multiplied by 1e5; every value here is the raw one (formatting to
  ×1e-5 happens only when a table is written).
* **Spectrum error** (point-cloud experiment, Fig. 11). For an estimate ``λ̂`` of the first
  ``k`` non-zero eigenvalues ``λ_1..λ_k``,

      s(λ̂, λ) = Σ_{i=1..k} |λ̂_i − λ_i| / λ_i,

  averaged over shapes. Its cumulative curve is ``c_j = Σ_{i≤j} |λ̂_i − λ_i| / λ_i``, averaged
  over shapes; ``c_k`` equals the spectrum error.

The metric classes accumulate sums and counts in float64 states with ``dist_reduce_fx="sum"``,
so ``compute()`` returns the exact mean over every shape seen on every process.
"""

from __future__ import annotations

import torch
from torchmetrics import Metric

from spec2shape.errors import InputError

__all__ = [
    "per_shape_squared_error",
    "shape_from_spectrum_error",
    "relative_spectrum_error",
    "spectrum_error",
    "cumulative_spectrum_error",
    "ShapeFromSpectrumError",
    "SpectrumError",
    "CumulativeSpectrumError",
]


def _check_pair(pred: torch.Tensor, target: torch.Tensor, ndim: int, what: str) -> None:
    """Raise ``ValueError`` unless ``pred`` and ``target`` are same-shaped ``ndim``-D tensors."""
    if pred.ndim != ndim or target.ndim != ndim:
        raise InputError(
            f"{what}: expected {ndim}-D tensors, got pred {tuple(pred.shape)} and target "
            f"{tuple(target.shape)}; pass batched inputs (add a leading batch axis)."
        )
    if pred.shape != target.shape:
        raise InputError(
            f"{what}: pred has shape {tuple(pred.shape)} but target has {tuple(target.shape)}; "
            "both must describe the same shapes with the same number of vertices / eigenvalues."
        )


def per_shape_squared_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean over vertices of the squared Euclidean distance, one value per shape.

    Parameters
    ----------
    pred, target : Tensor, float, shape (B, n, d)
        Predicted and ground-truth vertex positions in correspondence (same units, e.g. m).

    Returns
    -------
    Tensor, float64, shape (B,)
        ``(1/n) Σ_v ‖pred[b, v] − target[b, v]‖²`` in squared length units.
    """
    _check_pair(pred, target, 3, "shape-from-spectrum error")
    diff = pred.double() - target.double()
    return diff.pow(2).sum(dim=-1).mean(dim=-1)


def shape_from_spectrum_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Shape-from-spectrum error averaged over the batch (Tables 1–2, raw, not ×1e5).

    Parameters
    ----------
    pred, target : Tensor, float, shape (B, n, d)

    Returns
    -------
    Tensor, float64, shape ()
    """
    return per_shape_squared_error(pred, target).mean()


def relative_spectrum_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Element-wise relative eigenvalue error ``|λ̂_i − λ_i| / λ_i``.

    Parameters
    ----------
    pred : Tensor, float, shape (B, k)
        Estimated eigenvalues λ̂_1..λ̂_k.
    target : Tensor, float, shape (B, k)
        Ground-truth eigenvalues λ_1..λ_k (the constant mode λ_0 = 0 excluded); must be > 0.

    Returns
    -------
    Tensor, float64, shape (B, k)
        Dimensionless.

    Raises
    ------
    ValueError
        Shapes differ, or a ground-truth eigenvalue is ≤ 0 or not finite (λ_0 included by
        mistake, or an unfilled NaN row of the dataset).
    """
    _check_pair(pred, target, 2, "spectrum error")
    target = target.double()
    bad = ~(torch.isfinite(target) & (target > 0))
    if bool(bad.any()):
        rows = torch.nonzero(bad.any(dim=1)).flatten()[:10].tolist()
        raise InputError(
            "spectrum error: ground-truth eigenvalues must be finite and > 0 (λ_1..λ_k, the "
            f"constant mode λ_0 dropped); batch rows {rows} violate this. Check that the "
            "dataset's evals are filled (compute_spectra) and exclude λ_0."
        )
    return (pred.double() - target).abs() / target


def spectrum_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-shape spectrum error ``Σ_i |λ̂_i − λ_i| / λ_i``.

    Parameters
    ----------
    pred, target : Tensor, float, shape (B, k)
        See :func:`relative_spectrum_error`.

    Returns
    -------
    Tensor, float64, shape (B,)
    """
    return relative_spectrum_error(pred, target).sum(dim=1)


def cumulative_spectrum_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean cumulative relative eigenvalue error curve (Fig. 11).

    Parameters
    ----------
    pred, target : Tensor, float, shape (B, k)
        See :func:`relative_spectrum_error`.

    Returns
    -------
    Tensor, float64, shape (k,)
        Entry ``j`` (0-based) is the batch mean of ``Σ_{i=1..j+1} |λ̂_i − λ_i| / λ_i``; the last
        entry equals ``spectrum_error(pred, target).mean()``.
    """
    return relative_spectrum_error(pred, target).cumsum(dim=1).mean(dim=0)


class _MeanOverShapes(Metric):
    """Mean of a per-shape value over all shapes seen on all processes."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros((), dtype=torch.int64), dist_reduce_fx="sum")

    def _per_shape(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        values = self._per_shape(pred, target)
        self.total += values.sum()
        self.count += values.numel()

    def compute(self) -> torch.Tensor:
        if int(self.count) == 0:
            raise InputError(
                f"{type(self).__name__}.compute() called before any update(); feed at least "
                "one batch first."
            )
        return self.total / self.count


class ShapeFromSpectrumError(_MeanOverShapes):
    """Shape-from-spectrum error (Tables 1–2) accumulated over batches, raw (not ×1e5).

    ``update(pred (B, n, d), target (B, n, d))``; ``compute()`` → float64 scalar, the mean over
    shapes of :func:`per_shape_squared_error`.
    """

    def _per_shape(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return per_shape_squared_error(pred, target)


class ChamferShapeError(_MeanOverShapes):
    """Shape-from-spectrum error for point clouds: the symmetric Chamfer distance (squared
    nearest-neighbour distances, :func:`spec2shape.geometry.chamfer.chamfer_distance`), since
    a point-cloud decoder's points are not in correspondence with the target's.

    ``update(pred (B, p, d), target (B, q, d))``; ``compute()`` → float64 scalar.
    """

    def _per_shape(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        from spec2shape.geometry.chamfer import chamfer_distance

        return chamfer_distance(pred.double(), target.double(), reduction="none")


class SpectrumError(_MeanOverShapes):
    """Spectrum error ``Σ_i |λ̂_i − λ_i| / λ_i`` accumulated over batches.

    ``update(pred (B, k), target (B, k))``; ``compute()`` → float64 scalar, the mean over shapes.
    """

    def _per_shape(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return spectrum_error(pred, target)


class CumulativeSpectrumError(Metric):
    """Mean cumulative relative eigenvalue error curve (Fig. 11) accumulated over batches.

    Parameters
    ----------
    k : int
        Number of eigenvalues per spectrum (length of the curve).

    Notes
    -----
    ``update(pred (B, k), target (B, k))``; ``compute()`` → float64 ``(k,)``, the mean over
    shapes of the cumulative sums of :func:`relative_spectrum_error`.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, k: int, **kwargs) -> None:
        super().__init__(**kwargs)
        if int(k) < 1:
            raise InputError(f"CumulativeSpectrumError: k must be ≥ 1, got {k}.")
        self.k = int(k)
        self.add_state("total", torch.zeros(self.k, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros((), dtype=torch.int64), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        if target.ndim == 2 and target.shape[1] != self.k:
            raise InputError(
                f"CumulativeSpectrumError was built for k={self.k} eigenvalues but got "
                f"target of shape {tuple(target.shape)}; build it with k={target.shape[1]}."
            )
        curves = relative_spectrum_error(pred, target).cumsum(dim=1)
        self.total += curves.sum(dim=0)
        self.count += curves.shape[0]

    def compute(self) -> torch.Tensor:
        if int(self.count) == 0:
            raise InputError(
                "CumulativeSpectrumError.compute() called before any update(); feed at least "
                "one batch first."
            )
        return self.total / self.count
