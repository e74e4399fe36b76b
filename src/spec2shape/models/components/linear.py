"""Fixed linear shape models as encoder/decoder: parametric latent spaces.

The authors' journal extension (Marin et al., IJCV 2021) replaces the learnt autoencoder by
a *parametric model*: the latent code is the model's coefficient vector, the decoder is the
fixed model and π, ρ connect the spectrum to the coefficients. Here the model is linear,

    D(z) = m + zW                 (flattened coordinates; m: (n·d,), W: (c, n·d))
    E(x) = (x − m) W⁺             (least squares; W⁺ = W^T (W W^T)⁻¹ the pseudo-inverse)

with two ways of obtaining (m, W), both fitted once at the start of training from the
datamodule (``fit_to_data``, called by ``SpectralAutoencoder.setup``) and then saved as
buffers in the checkpoint:

* ``basis="pca"`` — principal components of the training shapes: m the training mean and
  W = √n · U^T with U (n·d, c) the first c right singular vectors of the centred training
  matrix (sign fixed: the largest entry of each component is positive). The √n makes
  ‖Δz‖² the mean over vertices of the squared vertex distance, so the π loss
  ‖π(λ) − E(X)‖² equals the shape error of D(π(λ)) within the span, and the codes are O(1)
  (their variances sum to the per-vertex variance). At c = rank the training shapes are
  reproduced exactly.
* ``basis="stored"`` — the generative model stored in the dataset file
  (:mod:`spec2shape.data.linear_model`, e.g. ICT-FaceKit's identity + expression
  blendshapes); the codes are the model's coefficients, E(X) recovers the stored
  ``factors/`` of every shape in the model's span (the prepared shapes), so π is
  supervised on the true coefficients.

Both work in the model's normalised coordinates ((x − offset)/scale, see
``SpectralAutoencoder``); ``fit_to_data`` receives the normalisation and maps the stored
model into them. Neither module has parameters: ℓ_X is a constant (the truncation error of
the basis) and only π and ρ train. Mesh mode (shapes in correspondence) only.
"""

from __future__ import annotations

import logging

import numpy as np
import torch
from torch import nn

from spec2shape.errors import InputError
from spec2shape.models.components.fixed import FixedModel
from spec2shape.models.hooks import InverseOfLinear

log = logging.getLogger(__name__)

__all__ = ["BASES", "LinearDecoder", "LinearEncoder", "pca_basis"]

BASES = ("pca", "stored")


def pca_basis(shapes: np.ndarray, n_components: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and first principal directions of a set of shapes in correspondence.

    Parameters
    ----------
    shapes : ndarray, shape (N, n, d)
    n_components : int
        At most min(N, n·d).

    Returns
    -------
    mean : ndarray, float64, shape (n·d,)
    components : ndarray, float64, shape (n_components, n·d)
        Orthonormal rows, by decreasing variance; each row's largest-magnitude entry > 0.
    """
    x = np.asarray(shapes, dtype=np.float64).reshape(len(shapes), -1)
    if not 1 <= n_components <= min(x.shape):
        raise InputError(
            f"PCA latent: latent_dim={n_components} must lie in [1, min(N_train={x.shape[0]}, "
            f"n·d={x.shape[1]})]; lower model.latent_dim."
        )
    mean = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
    vt = vt[:n_components]
    signs = np.sign(vt[np.arange(len(vt)), np.abs(vt).argmax(axis=1)])
    return mean, vt * signs[:, None]


class _LinearMap(FixedModel):
    unfitted = "has no basis yet: it is fitted from the training data"

    def __init__(self, n_vertices: int, dim: int, latent_dim: int, basis: str):
        if basis not in BASES:
            raise InputError(f"linear latent: basis must be one of {BASES}, got {basis!r}.")
        super().__init__(n_vertices, dim, latent_dim)
        self.basis = basis
        self.register_buffer("mean", torch.zeros(self.n_vertices * self.dim))

    def _name(self) -> str:
        return f"{type(self).__name__} ({self.basis})"

    def extra_repr(self) -> str:
        return f"basis={self.basis}, n_vertices={self.n_vertices}, latent_dim={self.latent_dim}"


class LinearDecoder(_LinearMap):
    """D(z) = m + zW, reshaped to ``(B, n_vertices, dim)``.

    Parameters
    ----------
    n_vertices, dim : int
        The template's vertices and coordinate dimension.
    latent_dim : int
        Number of components c (PCA) or of stored model coefficients.
    basis : {"pca", "stored"}
        See the module docstring.
    """

    def __init__(self, n_vertices: int, dim: int, latent_dim: int, basis: str = "pca"):
        super().__init__(n_vertices, dim, latent_dim, basis)
        self.register_buffer("weight", torch.zeros(self.latent_dim, self.n_vertices * self.dim))

    @staticmethod
    def latent_dim_from_data(path) -> int:
        """Number of coefficients of the linear model stored in the dataset file ``path``."""
        from spec2shape.data.linear_model import read_linear_model

        return read_linear_model(path).size

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        self._check_fitted()
        if z.ndim != 2 or z.shape[1] != self.latent_dim:
            raise InputError(f"LinearDecoder expects (B, {self.latent_dim}), got {tuple(z.shape)}.")
        return (self.mean + z @ self.weight).view(z.shape[0], self.n_vertices, self.dim)

    @torch.no_grad()
    def fit_to_data(self, datamodule, offset, scale, encoder: nn.Module | None = None) -> None:
        """Fit (m, W) from the datamodule, in the coordinates ``(x − offset) / scale``.

        Parameters
        ----------
        datamodule : SpectralDataModule
            Mesh mode; ``train_shapes()`` (PCA) or its file's ``linear_model/`` (stored).
        offset : Tensor, shape (n, d) or (1, d)
        scale : Tensor, scalar
        encoder : LinearEncoder, optional
            Set to the decoder's least-squares inverse.
        """
        if getattr(datamodule, "mode", "mesh") != "mesh":
            raise InputError(
                f"the {self.basis} linear latent decodes vertices in correspondence: use "
                "data.mode=mesh (a point-cloud model needs the learnt decoder)."
            )
        offset = np.broadcast_to(
            offset.detach().cpu().double().numpy(), (self.n_vertices, self.dim)
        )
        scale = float(scale)
        if self.basis == "pca":
            shapes = (np.asarray(datamodule.train_shapes(), dtype=np.float64) - offset) / scale
            self._check_template(shapes.shape[1:], "the training shapes")
            mean, components = pca_basis(shapes, self.latent_dim)
            weight = np.sqrt(self.n_vertices) * components
            explained = (components @ (shapes.reshape(len(shapes), -1) - mean).T).var(axis=1)
            total = shapes.reshape(len(shapes), -1).var(axis=0).sum()
            log.info(
                "PCA latent: %d components explain %.4f of the training variance",
                self.latent_dim,
                explained.sum() / total if total > 0 else 1.0,
            )
        else:
            from spec2shape.data.linear_model import read_linear_model

            model = read_linear_model(datamodule.path)
            self._check_template(model.mean.shape, f"the linear model of {datamodule.path}")
            if model.size != self.latent_dim:
                raise InputError(
                    f"{datamodule.path}: the stored linear model has {model.size} coefficients "
                    f"({'+'.join(model.factor_names)}) but model.latent_dim={self.latent_dim}; "
                    "set model.latent_dim=null (model=ict_basis does) so it is read from the data."
                )
            mean = ((model.mean - offset) / scale).ravel()
            weight = model.modes.reshape(model.size, -1) / scale
        self.mean.copy_(torch.as_tensor(mean))
        self.weight.copy_(torch.as_tensor(weight))
        self.fitted.fill_(True)
        if isinstance(encoder, InverseOfLinear):
            encoder.set_inverse(mean, weight)

    def _check_template(self, shape, what: str) -> None:
        if tuple(shape) != (self.n_vertices, self.dim):
            raise InputError(
                f"{what} have shape {tuple(shape)} per shape, the model "
                f"({self.n_vertices}, {self.dim})."
            )


class LinearEncoder(_LinearMap):
    """E(x) = (x − m) W⁺: least-squares coefficients of a shape in the decoder's basis.

    Parameters are those of :class:`LinearDecoder`; the basis is set by
    ``LinearDecoder.fit_to_data(..., encoder=this)`` (:meth:`set_inverse`).
    """

    def __init__(self, n_vertices: int, dim: int, latent_dim: int, basis: str = "pca"):
        super().__init__(n_vertices, dim, latent_dim, basis)
        self.register_buffer("weight", torch.zeros(self.n_vertices * self.dim, self.latent_dim))

    @torch.no_grad()
    def set_inverse(self, mean: np.ndarray, weight: np.ndarray) -> None:
        """Set E to the least-squares inverse of ``D(z) = mean + z weight``.

        Parameters
        ----------
        mean : ndarray, shape (n·d,)
        weight : ndarray, shape (latent_dim, n·d)
            Full row rank (independent modes), else the inverse is ill-posed.
        """
        weight = np.asarray(weight, dtype=np.float64)
        sv = np.linalg.svd(weight, compute_uv=False)
        if sv.size == 0 or sv[-1] <= 1e-10 * sv[0]:
            raise InputError(
                f"linear latent: the {self.basis} basis is rank deficient (singular values "
                f"{sv[0]:.3g} .. {sv[-1]:.3g}); lower model.latent_dim."
            )
        self.mean.copy_(torch.as_tensor(np.asarray(mean, dtype=np.float64)))
        self.weight.copy_(torch.as_tensor(np.linalg.pinv(weight)))
        self.fitted.fill_(True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self._check_fitted()
        if x.shape[1:] != (self.n_vertices, self.dim):
            raise InputError(
                f"LinearEncoder expects shapes (B, {self.n_vertices}, {self.dim}), got "
                f"{tuple(x.shape)}."
            )
        return (x.flatten(1) - self.mean) @ self.weight
