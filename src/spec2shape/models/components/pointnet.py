"""PointNet encoder for unordered point clouds (supplementary Sec. 1 of Marin et al. 2020).

Per-point shared MLP ``d → 64 → 128`` (1×1 convolutions), each layer followed by batch
norm; max-pool over the points → 128 features; tanh MLP ``128 → 64 → latent``.

Nonlinearity in the shared MLP: the paper lists only "followed by batch norm", and the
authors' code uses convolutions with linear activation, i.e. the shared MLP is affine per
point. Then the max-pooled feature ``max_i <w_c, x_i> + b_c`` is the support function of
the point cloud in 128 learnt directions — a valid permutation-invariant descriptor of the
convex hull. ``point_activation="none"`` (default) reproduces that; ``"relu"`` gives the
usual PointNet with ReLU after each batch norm, which can also describe non-convex detail.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from spec2shape.errors import InputError
from spec2shape.models.components.mlp import _check_sizes, glorot_init

__all__ = ["PointNetEncoder"]

_ACTIVATIONS = {"none": nn.Identity, "relu": nn.ReLU}


class PointNetEncoder(nn.Module):
    """Permutation-invariant encoder ``(B, N, d) → (B, latent_dim)``.

    Parameters
    ----------
    dim : int
        Point dimension (3, or 2 for planar data).
    latent_dim : int
        Size of the latent code; values in ``(-1, 1)`` (tanh output).
    point_features : sequence of int
        Widths of the shared per-point layers (paper: ``(64, 128)``); the last is the
        pooled feature size.
    hidden : sequence of int
        Widths of the tanh layers between pooling and the latent layer (paper: ``(64,)``).
    point_activation : {"none", "relu"}
        Nonlinearity after each per-point batch norm (see the module docstring).
    bn_momentum, bn_eps : float
        Settings of the per-point batch norms, torch's convention (default torch's 0.1,
        1e-5; the authors' Keras layers: 0.01, 1e-3, ``model=pointnet_authors``).

    Notes
    -----
    Batch-norm statistics of the per-point layers are taken over batch × points. Any
    number of points ``N ≥ 1`` is accepted (max-pooling is size agnostic).
    """

    def __init__(
        self,
        dim: int,
        latent_dim: int,
        point_features: Sequence[int] = (64, 128),
        hidden: Sequence[int] = (64,),
        point_activation: str = "none",
        bn_momentum: float = 0.1,
        bn_eps: float = 1e-5,
    ):
        super().__init__()
        _check_sizes(dim=dim, latent_dim=latent_dim)
        if point_activation not in _ACTIVATIONS:
            raise InputError(
                f"point_activation must be one of {sorted(_ACTIVATIONS)}, got {point_activation!r}."
            )
        self.dim, self.latent_dim = int(dim), int(latent_dim)
        layers: list[nn.Module] = []
        width = self.dim
        for w in map(int, point_features):
            layers += [
                nn.Conv1d(width, w, 1),
                nn.BatchNorm1d(w, eps=float(bn_eps), momentum=float(bn_momentum)),
                _ACTIVATIONS[point_activation](),
            ]
            width = w
        self.point_mlp = nn.Sequential(*layers)
        head: list[nn.Module] = []
        for w in [*map(int, hidden), self.latent_dim]:
            head += [nn.Linear(width, w), nn.Tanh()]
            width = w
        self.head = nn.Sequential(*head)
        glorot_init(self)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if points.ndim != 3 or points.shape[2] != self.dim:
            raise InputError(
                f"PointNetEncoder expects (B, N, {self.dim}) point clouds, got "
                f"{tuple(points.shape)}."
            )
        features = self.point_mlp(points.transpose(1, 2))  # (B, C, N)
        return self.head(features.amax(dim=2))
