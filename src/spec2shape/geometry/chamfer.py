"""Batched nearest neighbours and Chamfer distance in torch (any device, differentiable).

Memory is one (B, N, M) score matrix at a time (4 * B * N * M bytes in float32; no
(B, N, M, d) difference tensor is formed). It is used under ``no_grad`` only to find the
nearest neighbours; distances and gradients come from the selected pairs, so the backward
pass costs O(B * (N + M) * d).
"""

from __future__ import annotations

import torch

from spec2shape.errors import InputError

__all__ = ["nearest_neighbors", "chamfer_distance"]


def _check_pair(x: torch.Tensor, y: torch.Tensor) -> None:
    if x.ndim != 3 or y.ndim != 3:
        raise InputError(
            f"point sets must be batched (B, N, d) tensors, got shapes {tuple(x.shape)} and "
            f"{tuple(y.shape)}; add a batch dimension with .unsqueeze(0)."
        )
    if x.shape[0] != y.shape[0] or x.shape[2] != y.shape[2]:
        raise InputError(
            f"batch size and point dimension must match, got {tuple(x.shape)} and {tuple(y.shape)}."
        )
    if x.shape[1] == 0 or y.shape[1] == 0:
        raise InputError(f"empty point set: shapes {tuple(x.shape)} and {tuple(y.shape)}.")


def nearest_neighbors(x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For every point of ``x`` the nearest point of ``y`` (same batch element).

    Parameters
    ----------
    x : Tensor, float, shape (B, N, d)
    y : Tensor, float, shape (B, M, d)
        Same device and dtype as ``x``.

    Returns
    -------
    dist2 : Tensor, shape (B, N)
        Squared Euclidean distance ``||x_i - y_{idx_i}||^2``; differentiable w.r.t. ``x``
        and ``y`` (the gradient flows through the selected pairs).
    idx : Tensor, int64, shape (B, N)
        Index into ``y``'s second dimension.

    Notes
    -----
    The neighbour is found with the matrix-product expansion of the squared distance (as
    ``torch.cdist`` does internally for large sets), which loses digits when points are
    far from the origin relative to their spacing: candidates whose distances differ by
    less than about ``eps * |x|^2`` may be swapped. The squared distance of the selected
    pair is then recomputed directly from the coordinates, so ``dist2`` is accurate to
    working precision and its gradient is well defined at 0.
    """
    _check_pair(x, y)
    idx = _nearest_index(x, y)
    return _pair_dist2(x, y, idx), idx


@torch.no_grad()
def _nearest_index(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Row-wise argmin of ``||x_i - y_j||^2``, shape (B, N), int64.

    ``||x_i||^2`` is constant along a row, so the argmin of ``||y_j||^2 - 2 x_i.y_j`` (one
    batched GEMM, ``baddbmm``) is the nearest neighbour; reducing along the last, contiguous
    axis is several times faster than along the other one, so each direction gets its own
    matrix.
    """
    score = torch.baddbmm((y * y).sum(-1).unsqueeze(1), x, y.transpose(1, 2), alpha=-2.0)
    return score.argmin(dim=2)


def _pair_dist2(x: torch.Tensor, y: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``||x[b, i] - y[b, idx[b, i]]||^2``, shape (B, N), differentiable."""
    nearest = torch.gather(y, 1, idx.unsqueeze(-1).expand(-1, -1, y.shape[2]))
    return ((x - nearest) ** 2).sum(dim=-1)


def chamfer_distance(
    x: torch.Tensor, y: torch.Tensor, reduction: str = "mean", squared: bool = True
) -> torch.Tensor:
    """Symmetric Chamfer distance between batched point sets.

    ``CD(X, Y) = mean_i min_j D(x_i, y_j) + mean_j min_i D(y_j, x_i)`` with
    ``D = ||.||^2`` when ``squared`` (the default here, used by the evaluation metrics so
    that point-cloud errors are in length² like Table 1's) or ``D = ||.||`` otherwise — the
    authors' TensorFlow training loss uses plain, unsquared distances, which is what
    ``SpectralAutoencoder(recon="chamfer")`` trains with by default. Units: squared length
    units resp. length units.

    Parameters
    ----------
    x : Tensor, float, shape (B, N, d)
    y : Tensor, float, shape (B, M, d)
    reduction : {"mean", "sum", "none"}
        Over the batch: mean, sum, or the per-pair values (B,).
    squared : bool
        Squared nearest-neighbour distances (default) or plain distances.

    Returns
    -------
    Tensor
        Scalar, or shape (B,) for ``reduction="none"``; differentiable.
    """
    if reduction not in ("mean", "sum", "none"):
        raise InputError(f"reduction must be 'mean', 'sum' or 'none', got {reduction!r}.")
    _check_pair(x, y)
    d_xy = _pair_dist2(x, y, _nearest_index(x, y))
    d_yx = _pair_dist2(y, x, _nearest_index(y, x))
    if not squared:
        # sqrt has an infinite derivative at 0; coincident pairs get a zero gradient instead.
        d_xy = _safe_sqrt(d_xy)
        d_yx = _safe_sqrt(d_yx)
    cd = d_xy.mean(dim=1) + d_yx.mean(dim=1)
    if reduction == "mean":
        return cd.mean()
    if reduction == "sum":
        return cd.sum()
    return cd


def _safe_sqrt(d2: torch.Tensor) -> torch.Tensor:
    positive = d2 > 0
    return torch.where(positive, torch.sqrt(torch.where(positive, d2, torch.ones_like(d2))), 0.0)
