"""Tiny SpectralAutoencoders: the keyword arguments of a mesh-MLP / PointNet model, the linear
(PCA / stored basis) variant, and a family of shapes whose spectra determine them."""

from __future__ import annotations

import torch

from spec2shape.models.spectral_ae import SpectralAutoencoder

MLP = "spec2shape.models.components.mlp."


def model_kwargs(n=40, dim=3, k=6, latent=5, pointnet=False, **over):
    enc = (
        {
            "_target_": "spec2shape.models.components.pointnet.PointNetEncoder",
            "dim": dim,
            "latent_dim": latent,
        }
        if pointnet
        else {"_target_": MLP + "MeshEncoder", "n_vertices": n, "dim": dim, "latent_dim": latent}
    )
    kw = dict(
        encoder=enc,
        decoder={
            "_target_": MLP + "MeshDecoder",
            "n_vertices": n,
            "dim": dim,
            "latent_dim": latent,
        },
        pi={"_target_": MLP + "SpectralMLP", "in_features": k, "out_features": latent},
        rho={"_target_": MLP + "SpectralMLP", "in_features": latent, "out_features": k},
        k=k,
        latent_dim=latent,
        n_vertices=n,
        dim=dim,
        recon="chamfer" if pointnet else "mse",
        shape_normalization="global" if pointnet else "vertex",
    )
    kw.update(over)
    return kw


def scaled_family(n_shapes=16, n=40, k=6, seed=0):
    """Shapes ``s · T`` of a fixed random template T and their exactly scaled spectra.

    Laplace–Beltrami eigenvalues scale as ``λ(sT) = λ(T) / s²``, so the spectrum determines
    the shape and shape-from-spectrum is well posed on this family.
    """
    g = torch.Generator().manual_seed(seed)
    template = torch.randn(n, 3, generator=g)
    base = torch.cumsum(torch.rand(k, generator=g) + 0.5, 0)
    s = torch.linspace(0.6, 1.4, n_shapes)
    return {
        "vertices": s[:, None, None] * template,
        "evals": base / s[:, None] ** 2,
        "index": torch.arange(n_shapes),
    }


def linear_autoencoder(
    basis: str, latent_dim: int, n_vertices: int = 15, k: int = 4, normalization="vertex"
) -> SpectralAutoencoder:
    """A SpectralAutoencoder with the linear encoder/decoder and tiny π, ρ."""
    net = {"n_vertices": n_vertices, "dim": 3, "latent_dim": latent_dim, "basis": basis}
    spectral = {"_target_": "spec2shape.models.components.SpectralMLP", "hidden": [8]}
    return SpectralAutoencoder(
        encoder={"_target_": "spec2shape.models.components.LinearEncoder", **net},
        decoder={"_target_": "spec2shape.models.components.LinearDecoder", **net},
        pi={**spectral, "in_features": k, "out_features": latent_dim},
        rho={**spectral, "in_features": latent_dim, "out_features": k},
        k=k, latent_dim=latent_dim, n_vertices=n_vertices, shape_normalization=normalization,
    )  # fmt: skip


def tiny_model(**over) -> SpectralAutoencoder:
    """A mesh-MLP SpectralAutoencoder of :func:`model_kwargs` (40 vertices, k=6, latent 5)."""
    return SpectralAutoencoder(**model_kwargs(**over))
