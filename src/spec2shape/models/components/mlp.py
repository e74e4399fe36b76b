"""Fully connected building blocks: the mesh autoencoder and the spectral maps π and ρ.

Architectures follow the supplementary material (Sec. 1) of Marin et al., 3DV 2020:

* mesh encoder ``n·d → 300 → 200 → latent`` and decoder ``latent → 200 → n·d``, tanh after
  every layer except the decoder's output layer (linear). The latent code therefore lies
  in ``(-1, 1)^latent``.
* π (spectrum → latent) and ρ (latent → spectrum): batch norm on the input, then hidden
  layers ``80, 160, 320, 640, 320, 160, 80`` each as ``Linear → SELU → BatchNorm`` (the
  order used by the authors' code), and a linear output layer.

All ``nn.Linear`` layers use Glorot-uniform weights and zero biases (the initialisation of
the authors' Keras layers) instead of torch's default.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["MeshEncoder", "MeshDecoder", "SpectralMLP", "glorot_init"]


def glorot_init(module: nn.Module) -> None:
    """Glorot-uniform weights, zero biases for every ``nn.Linear`` / ``nn.Conv1d`` inside."""
    for m in module.modules():
        if isinstance(m, nn.Linear | nn.Conv1d):
            nn.init.xavier_uniform_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def _check_sizes(**sizes: int) -> None:
    for name, value in sizes.items():
        if int(value) != value or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}.")


class MeshEncoder(nn.Module):
    """Flatten the vertices of a shape and map them to a latent code.

    Parameters
    ----------
    n_vertices, dim : int
        Vertices per shape and coordinate dimension (3 for surfaces, 2 for planar contours).
    latent_dim : int
        Size of the latent code.
    hidden : sequence of int
        Hidden layer widths (paper: ``(300, 200)``).

    Shapes
    ------
    ``(B, n_vertices, dim)`` float → ``(B, latent_dim)``, values in ``(-1, 1)``.
    """

    def __init__(
        self, n_vertices: int, dim: int, latent_dim: int, hidden: Sequence[int] = (300, 200)
    ):
        super().__init__()
        _check_sizes(n_vertices=n_vertices, dim=dim, latent_dim=latent_dim)
        self.n_vertices, self.dim, self.latent_dim = int(n_vertices), int(dim), int(latent_dim)
        widths = [self.n_vertices * self.dim, *map(int, hidden), self.latent_dim]
        layers: list[nn.Module] = []
        for w_in, w_out in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Linear(w_in, w_out), nn.Tanh()]
        self.net = nn.Sequential(*layers)
        glorot_init(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[1:] != (self.n_vertices, self.dim):
            raise ValueError(
                f"MeshEncoder expects shapes (B, {self.n_vertices}, {self.dim}), got "
                f"{tuple(x.shape)}; the model was built for a different mesh (check "
                "model.n_vertices / model.dim against the dataset)."
            )
        return self.net(x.flatten(1))


class MeshDecoder(nn.Module):
    """Map a latent code to ``n_vertices`` points in R^dim (tanh hidden layers, linear output).

    Parameters
    ----------
    n_vertices, dim : int
        Output points per shape (mesh vertices or point-cloud points) and their dimension.
    latent_dim : int
        Size of the latent code.
    hidden : sequence of int
        Hidden layer widths (paper: ``(200,)``).

    Shapes
    ------
    ``(B, latent_dim)`` → ``(B, n_vertices, dim)``, same units as the training coordinates.
    """

    def __init__(self, n_vertices: int, dim: int, latent_dim: int, hidden: Sequence[int] = (200,)):
        super().__init__()
        _check_sizes(n_vertices=n_vertices, dim=dim, latent_dim=latent_dim)
        self.n_vertices, self.dim, self.latent_dim = int(n_vertices), int(dim), int(latent_dim)
        widths = [self.latent_dim, *map(int, hidden)]
        layers: list[nn.Module] = []
        for w_in, w_out in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Linear(w_in, w_out), nn.Tanh()]
        layers.append(nn.Linear(widths[-1], self.n_vertices * self.dim))
        self.net = nn.Sequential(*layers)
        glorot_init(self)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z).view(z.shape[0], self.n_vertices, self.dim)


class SpectralMLP(nn.Module):
    """π / ρ: ``BatchNorm(in) → [Linear → SELU → BatchNorm] × len(hidden) → Linear``.

    Parameters
    ----------
    in_features, out_features : int
        π: ``k → latent_dim``; ρ: ``latent_dim → k``.
    hidden : sequence of int
        Hidden widths (paper: ``(80, 160, 320, 640, 320, 160, 80)``).
    input_norm : bool
        Batch norm on the raw input (the eigenvalues for π, the latent code for ρ). It makes
        π invariant to the global scale of the eigenvalues of the training set.
    bn_momentum, bn_eps : float
        Settings of every batch norm, torch's convention: running ← (1 − momentum) · running
        + momentum · batch statistic (default torch's 0.1, 1e-5; the authors' Keras layers:
        Keras momentum 0.99 ⇒ 0.01, epsilon 1e-3, ``model=mesh_mlp_authors``).

    Notes
    -----
    In training mode BatchNorm needs at least 2 samples per batch; in eval mode it uses the
    running statistics, so the output of each sample is independent of the rest of the
    batch and a batch of one works.

    Shapes
    ------
    ``(B, in_features)`` → ``(B, out_features)``.
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        hidden: Sequence[int] = (80, 160, 320, 640, 320, 160, 80),
        input_norm: bool = True,
        bn_momentum: float = 0.1,
        bn_eps: float = 1e-5,
    ):
        super().__init__()
        _check_sizes(in_features=in_features, out_features=out_features)
        self.in_features, self.out_features = int(in_features), int(out_features)

        def norm(width: int) -> nn.BatchNorm1d:
            return nn.BatchNorm1d(width, eps=float(bn_eps), momentum=float(bn_momentum))

        layers: list[nn.Module] = [norm(self.in_features)] if input_norm else []
        width = self.in_features
        for w in map(int, hidden):
            layers += [nn.Linear(width, w), nn.SELU(), norm(w)]
            width = w
        layers.append(nn.Linear(width, self.out_features))
        self.net = nn.Sequential(*layers)
        glorot_init(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 2 or x.shape[1] != self.in_features:
            raise ValueError(
                f"SpectralMLP expects (B, {self.in_features}) inputs, got {tuple(x.shape)}."
            )
        return self.net(x)
