"""The SMAL shape/pose parameters as latent space: the fixed skinning model as decoder.

The IJCV 2021 parametric latent for SMAL animals: the latent code is the model's own
parameters, the decoder the fixed model, π and ρ connect the spectrum to the parameters,

    z = [β (b), vec(r) (3 J)],        D(z) = (LBS(β, r) − offset) / scale,

with β the shape coefficients, r the axis-angle rotation of every joint *including the root*
(row-major, joint by joint: the layout of ``factors/betas`` and ``factors/pose``), LBS the
skinning of :mod:`spec2shape.geometry.skinning` and (offset, scale) the model's coordinate
normalisation (``SpectralAutoencoder``), applied after skinning since LBS is not linear.
The root rotation stays in z so that z is exactly the stored parameters (prepared animals
have r_root = 0, which π then learns); there is no translation parameter, so meshes to
encode must be placed as the model places them (root joint at the rest position).

The encoder E(X) returns a shape's parameters:

* *stored*: for file rows (the batch's ``index``) the stored factors, kept as the buffer
  ``codes`` (N, b + 3J). They are used only where they reproduce X, i.e. where
  ``RMS_v ‖D(codes[row]) − X_v‖`` (normalised units) is at most ``tolerance``; so a
  checkpoint applied to another file, or a modified shape, falls through to
* *fitted*: Levenberg–Marquardt on ``min_z ‖D(z) − X‖²`` from z = 0 (the rest template),
  ``fit_steps`` iterations in float64, per shape
  ``δ = −(JᵀJ + μ diag(JᵀJ))⁻¹ Jᵀ r``, the Jacobian J = ∂D/∂z by forward-mode autograd
  (``torch.func.jacfwd``); a step is kept if it lowers the residual (μ ← μ/3) and else
  rejected (μ ← 4μ). Used for meshes without stored factors (applications, ``encode``).

Training therefore supervises π on the true parameters (as the stored linear basis does),
at the cost of one decode per batch for the check. A joint that moves no vertex has no
effect on D: the fit leaves its rotation at 0, which may differ from a stored value.

Both modules have no parameters; their arrays are buffers, sized from the data at
``fit_to_data`` (the file's ``smal_model/`` group, :mod:`spec2shape.data.smal_model`) or
from the checkpoint when loading, so checkpoints are self-contained. The encoder uses the
decoder's arrays (``attach_decoder``, called by ``SpectralAutoencoder``). Mesh mode only.
"""

from __future__ import annotations

import logging

import numpy as np
import torch
from torch import nn

from spec2shape.errors import InputError
from spec2shape.geometry.skinning import blend_skinning
from spec2shape.models.components.fixed import FixedModel
from spec2shape.models.hooks import StoredCodes

log = logging.getLogger(__name__)

__all__ = ["SMALDecoder", "SMALEncoder"]

_MODEL_BUFFERS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights")


class _DataSizedBuffers(FixedModel):
    """Buffers whose sizes come from the data: loading a checkpoint resizes them first."""

    unfitted = "has no SMAL model yet: it is read from the dataset file"

    def __init__(self, n_vertices: int, dim: int, latent_dim: int):
        if dim != 3:
            raise InputError(f"the SMAL latent decodes 3-D vertices, got dim={dim}.")
        super().__init__(n_vertices, dim, latent_dim)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        for name, buffer in self._buffers.items():
            stored = state_dict.get(prefix + name)
            if buffer is not None and stored is not None and stored.shape != buffer.shape:
                self._buffers[name] = buffer.new_empty(stored.shape)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


class SMALDecoder(_DataSizedBuffers):
    """D(z) = (LBS(β, r) − offset) / scale, reshaped to ``(B, n_vertices, 3)``.

    Parameters
    ----------
    n_vertices, dim : int
        The template's vertices and coordinate dimension (must be 3).
    latent_dim : int
        b + 3 J (``model.latent_dim=null`` reads it from the data).
    """

    def __init__(self, n_vertices: int, dim: int, latent_dim: int):
        super().__init__(n_vertices, dim, latent_dim)
        for name in _MODEL_BUFFERS:
            self.register_buffer(name, torch.zeros(0))
        self.register_buffer("parents", torch.zeros(0, dtype=torch.int64))
        self.register_buffer("offset", torch.zeros(1, 3))
        self.register_buffer("scale", torch.ones(()))

    @staticmethod
    def latent_dim_from_data(path) -> int:
        """b + 3 J of the SMAL model stored in the dataset file ``path``."""
        from spec2shape.data.smal_model import read_smal_model

        return read_smal_model(path).latent_dim

    @property
    def n_joints(self) -> int:
        return int(self.parents.shape[0])

    @property
    def n_betas(self) -> int:
        return self.latent_dim - 3 * self.n_joints

    def split(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``z`` (B, b + 3J) → β (B, b) and r (B, J, 3)."""
        if z.ndim != 2 or z.shape[1] != self.latent_dim:
            raise InputError(f"SMALDecoder expects (B, {self.latent_dim}), got {tuple(z.shape)}.")
        b = self.n_betas
        return z[:, :b], z[:, b:].reshape(z.shape[0], self.n_joints, 3)

    def skin(self, z: torch.Tensor) -> torch.Tensor:
        """LBS(β, r) in the model's length unit, in the dtype of ``z``: (B, n, 3)."""
        self._check_fitted()
        betas, pose = self.split(z)
        arrays = [getattr(self, name).to(z.dtype) for name in _MODEL_BUFFERS]
        if arrays[2].numel() == 0:  # no pose correctives
            arrays[2] = None
        return blend_skinning(*arrays, self.parents.tolist(), betas, pose)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return (self.skin(z) - self.offset.to(z.dtype)) / self.scale.to(z.dtype)

    @torch.no_grad()
    def fit_to_data(self, datamodule, offset, scale, encoder: nn.Module | None = None) -> None:
        """Read the SMAL model of the datamodule's file; normalise by ``(x − offset)/scale``.

        Parameters
        ----------
        datamodule : SpectralDataModule
            Mesh mode, a file with ``smal_model/`` and ``factors/{betas,pose}``.
        offset : Tensor, shape (n, 3) or (1, 3)
        scale : Tensor, scalar
        encoder : SMALEncoder, optional
            Receives every file row's stored parameters (:meth:`SMALEncoder.set_codes`).
        """
        from spec2shape.data.smal_model import read_smal_model

        if getattr(datamodule, "mode", "mesh") != "mesh":
            raise InputError(
                "the SMAL latent decodes vertices in correspondence: use data.mode=mesh."
            )
        stored = read_smal_model(datamodule.path)
        model = stored.model
        if model.v_template.shape != (self.n_vertices, 3):
            raise InputError(
                f"{datamodule.path}: the stored SMAL model has {model.v_template.shape[0]} "
                f"vertices, the model {self.n_vertices}."
            )
        if stored.latent_dim != self.latent_dim:
            raise InputError(
                f"{datamodule.path}: the SMAL latent has {stored.latent_dim} parameters "
                f"({stored.n_betas} betas + 3 x {model.n_joints} joint rotations) but "
                f"model.latent_dim={self.latent_dim}; set model.latent_dim=null "
                "(model=smal_params does) so that it is read from the data."
            )
        dtype = self.scale.dtype
        arrays = {
            "v_template": model.v_template,
            "shapedirs": model.shapedirs[:, :, : stored.n_betas],
            "posedirs": np.zeros(0) if model.posedirs is None else model.posedirs,
            "J_regressor": model.J_regressor,
            "weights": model.weights,
        }
        for name, value in arrays.items():
            setattr(self, name, torch.as_tensor(value, dtype=dtype, device=self.scale.device))
        self.parents = torch.as_tensor(model.parents, dtype=torch.int64, device=self.scale.device)
        self.offset = offset.detach().to(self.scale).clone()
        self.scale = scale.detach().to(self.scale).clone()
        self.fitted.fill_(True)
        if isinstance(encoder, StoredCodes):
            encoder.set_codes(
                np.concatenate([stored.betas, stored.pose.reshape(len(stored.pose), -1)], 1)
            )


class SMALEncoder(_DataSizedBuffers):
    """E(X): the stored parameters of file rows that they reproduce, else a LM fit.

    Parameters
    ----------
    n_vertices, dim, latent_dim : int
        As for :class:`SMALDecoder`.
    fit_steps : int
        Levenberg–Marquardt iterations from z = 0.
    tolerance : float
        Largest RMS vertex distance (normalised units) at which stored parameters count as
        the shape's own.
    """

    accepts_rows = True

    def __init__(
        self, n_vertices: int, dim: int, latent_dim: int, fit_steps: int = 30, tolerance=1e-4
    ):
        super().__init__(n_vertices, dim, latent_dim)
        if int(fit_steps) != fit_steps or fit_steps < 0 or not tolerance > 0:
            raise InputError(
                f"fit_steps must be an integer >= 0 and tolerance > 0, got {fit_steps!r}, "
                f"{tolerance!r}."
            )
        self.fit_steps, self.tolerance = int(fit_steps), float(tolerance)
        self.register_buffer("codes", torch.zeros(0, self.latent_dim))
        self._decoder: list[SMALDecoder] = []  # a reference, not a submodule

    def attach_decoder(self, decoder: nn.Module) -> None:
        """Use ``decoder`` (a :class:`SMALDecoder`) for the check and the fit."""
        if not isinstance(decoder, SMALDecoder):
            raise TypeError(
                f"SMALEncoder needs the SMAL decoder (model=smal_params), got "
                f"{type(decoder).__name__}."
            )
        self._decoder[:] = [decoder]

    @torch.no_grad()
    def set_codes(self, codes: np.ndarray) -> None:
        """Stored parameters of every file row, (N, latent_dim)."""
        codes = torch.as_tensor(np.asarray(codes), dtype=self.codes.dtype, device=self.codes.device)
        if codes.ndim != 2 or codes.shape[1] != self.latent_dim:
            raise InputError(f"codes must be (N, {self.latent_dim}), got {tuple(codes.shape)}.")
        self.codes = codes
        self.fitted.fill_(True)

    @property
    def decoder(self) -> SMALDecoder:
        if not self._decoder:
            raise RuntimeError(
                "SMALEncoder has no decoder: SpectralAutoencoder attaches its SMALDecoder; "
                "alone, call attach_decoder(decoder)."
            )
        return self._decoder[0]

    @torch.no_grad()
    def forward(self, x: torch.Tensor, rows: torch.Tensor | None = None) -> torch.Tensor:
        """Parameters (B, latent_dim) of normalised shapes ``x`` (B, n, 3), file ``rows`` (B,)."""
        if x.ndim != 3 or x.shape[1:] != (self.n_vertices, 3):
            raise InputError(
                f"SMALEncoder expects shapes (B, {self.n_vertices}, 3), got {tuple(x.shape)}."
            )
        z = x.new_zeros(x.shape[0], self.latent_dim)
        todo = torch.ones(x.shape[0], dtype=torch.bool, device=x.device)
        if rows is not None and self.codes.shape[0] > 0:
            rows = torch.as_tensor(rows, device=x.device).long()
            known = (rows >= 0) & (rows < self.codes.shape[0])
            if bool(known.any()):
                candidate = self.codes[rows[known]].to(x.dtype)
                rms = (self.decoder(candidate) - x[known]).pow(2).sum(-1).mean(-1).sqrt()
                ok = torch.zeros_like(todo)
                ok[known] = rms <= self.tolerance
                z[ok] = candidate[(rms <= self.tolerance)]
                todo &= ~ok
        if bool(todo.any()):
            z[todo] = self.fit(x[todo]).to(x.dtype)
        return z

    @torch.no_grad()
    def fit(self, x: torch.Tensor) -> torch.Tensor:
        """Levenberg–Marquardt fit of z to normalised shapes ``x`` (B, n, 3), float64 (B, c)."""
        decoder = self.decoder
        target = x.double().reshape(x.shape[0], -1)
        z = target.new_zeros(x.shape[0], self.latent_dim)

        def residual(z):
            return decoder(z).reshape(z.shape[0], -1) - target

        r = residual(z)
        cost = r.pow(2).sum(-1)
        mu = torch.full_like(cost, 1e-3)
        eye = torch.eye(self.latent_dim, dtype=z.dtype, device=z.device)
        for _ in range(self.fit_steps):
            # Shapes are independent: ∂r_b/∂u of r(z + u) is shape b's own Jacobian (B, m, c).
            jac = torch.func.jacfwd(lambda u, z=z: residual(z + u))(torch.zeros_like(z[0]))
            A = jac.transpose(1, 2) @ jac
            g = (jac.transpose(1, 2) @ r[..., None])[..., 0]
            diag = A.diagonal(dim1=1, dim2=2)
            # Marquardt scaling; a parameter that moves nothing gets a tiny floor (δ = 0).
            damp = diag.clamp_min(1e-12 * diag.amax(-1, keepdim=True).clamp_min(1e-300))
            step = torch.linalg.solve(A + mu[:, None, None] * damp[..., None] * eye, -g)
            r_new = residual(z + step)
            cost_new = r_new.pow(2).sum(-1)
            better = cost_new < cost
            z = torch.where(better[:, None], z + step, z)
            r = torch.where(better[:, None], r_new, r)
            cost = torch.where(better, cost_new, cost)
            mu = torch.where(better, mu / 3.0, mu * 4.0)
        return z
