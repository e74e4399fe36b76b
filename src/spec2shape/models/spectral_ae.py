"""The spectral autoencoder of Marin et al. (3DV 2020) as a LightningModule.

An autoencoder ``X ≈ D(E(X))`` whose latent space is tied to the spectrum λ1..λk by two
learnt maps, π (spectrum → latent) and ρ (latent → spectrum), trained jointly with
ℓ = ℓ_X + α (ℓ_π + ℓ_ρ); shape from spectrum is ``D(π(λ))``, spectrum from shape ``ρ(E(X))``.

Reduction (``loss_reduction``), per shape, then the mean over the batch:

    "authors" (default; what the authors' code differentiates — Keras MSE over the xyz
    coordinates summed over vertices, the spectral terms as MSE over k and over the latent):
        ℓ_X = Σ_v (1/d) ‖x̂_v − x_v‖²,  ℓ_π = (1/m) ‖π(λ) − E(X)‖²,  ℓ_ρ = (1/k) ‖ρ(E(X)) − λ‖²
    "mean" (the printed Eqs. 3–5):
        ℓ_X = (1/n) Σ_v ‖x̂_v − x_v‖²,   ℓ_π + ℓ_ρ = (1/k) (‖π(λ) − E(X)‖² + ‖ρ(E(X)) − λ‖²)

with n vertices, d coordinates, m = latent_dim: "authors" weighs ℓ_X n/d times more than
"mean", so the same α = 1e-4 means different balances (``batch_reduction="sum"``: summed
over the batch instead, the authors' loop; see the parameter). For point
clouds (``recon="chamfer"``) ℓ_X is the symmetric Chamfer distance with *unsquared*
nearest-neighbour distances (the authors'; ``chamfer_squared=True`` squares them), and under
"authors" the spectral terms are summed over the batch while the Chamfer term is averaged
(as in the authors' PointNet script), i.e. α acts as α·B per shape.

Units. Every dataset file declares its length unit (``length_unit``); the objective is
computed in ``objective_unit`` (metres by default, as the authors' COMA training), whatever
the storage unit: with c = metres per data unit / metres per objective unit, ℓ_X is scaled
by c² (c for unsquared Chamfer), ρ's residual and π's input by 1/c² (eigenvalues are
1/length²; π's input batch norm has an eps that is not scale-free). ρ predicts in the
objective's unit (raw: ρ's last layer emits m⁻², as the authors'), converted to the data's
only by ``latent_to_spectrum``. So α means the paper's α on every dataset and cm or m
storage give the same updates (``objective_unit=None``: the data's own unit). Logged
metrics (``sfs_error``, ``spectrum_error``) stay in data units.

Gradient flow. Both spectral terms also reach the encoder through ``E(X)`` (as in the
authors' code): the spectrum shapes the latent space; ``detach_latent=True`` stops that
gradient (an ablation). With Adam, α matters only for the encoder (π, ρ, D each get one
term's gradient). Every ``grad_norm_every`` steps the encoder gradient norm of each
weighted term is logged, ``train/grad_encoder/{recon,pi,rho,rho_over_recon,pi_over_recon}``.

Spectrum and shape standardisation (reparametrisations; the loss stays the one above).
ρ predicts standardised eigenvalues, ``mean + std ⊙ ρ_net(z)`` with per-eigenvalue training
statistics (``standardize_spectrum=False``: the authors' raw output). ``E`` encodes
``(X − offset) / scale`` and ``D`` outputs ``offset + scale · D_net(z)`` (``offset``: training
mean shape, ``"vertex"``, or mean point, ``"global"``; ``scale``: RMS deviation from it), so
the first tanh layer does not saturate for data in centimetres; ``"unit"`` (the authors'):
raw coordinates in ``objective_unit`` (metres); ``"none"``: data units.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import hydra.utils
import numpy as np
import pytorch_lightning as pl
import torch
from omegaconf import DictConfig, OmegaConf
from pytorch_lightning.utilities import rank_zero_warn
from torch import nn

from spec2shape.data.batch import batch_shapes
from spec2shape.data.schema import length_unit_metres
from spec2shape.errors import InputError
from spec2shape.geometry.chamfer import chamfer_distance
from spec2shape.models.hooks import BlendedResidual, DecoderAttached, FittedToCodes, FittedToData

log = logging.getLogger(__name__)

__all__ = ["SpectralAutoencoder"]

_DEFAULT_OPTIMIZER = {"_target_": "torch.optim.Adam", "lr": 1e-4}
_RECON = ("mse", "chamfer")
_SHAPE_NORMALIZATION = ("vertex", "global", "unit", "none")
_REDUCTIONS = ("authors", "mean")
_RHO_UNITS = ("objective", "data")
_BATCH_REDUCTIONS = ("mean", "sum")
_RHO_UNIT_KEY = "raw_spectrum_in_objective_unit"


def _plain(cfg: Any) -> Any:
    """DictConfig → resolved plain container (interpolations such as ``${..k}`` resolved
    against the full run config while it is still attached), anything else unchanged."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


class SpectralAutoencoder(pl.LightningModule):
    """Autoencoder E, D with latent–spectrum connections π, ρ.

    Parameters
    ----------
    encoder, decoder, pi, rho : mapping
        Hydra configs (``_target_`` + kwargs) of the four networks; they are instantiated
        here and stored as plain dicts in the hyper-parameters, so
        ``SpectralAutoencoder.load_from_checkpoint(path)`` rebuilds the model without the
        Hydra run directory. Expected interfaces: the encoder maps ``(B, n, d)`` to
        ``(B, latent_dim)``, the decoder ``(B, latent_dim)`` to ``(B, n_vertices, d)``,
        π ``(B, k) → (B, latent_dim)`` and ρ ``(B, latent_dim) → (B, k)``. An encoder with
        ``accepts_rows = True`` (the SMAL latent) also gets the batch's file rows
        (``rows=batch["index"]``) in the loss and ``spectrum_error``; one with
        ``attach_decoder`` is given the decoder.
    optimizer : mapping, optional
        Hydra config of the optimizer *without* ``params`` (e.g. ``_partial_: true``);
        default Adam, lr 1e-4 (the paper's).
    scheduler : mapping, optional
        Hydra config of an LR scheduler without ``optimizer``; monitored on ``val/loss``.
    k : int
        Number of eigenvalues λ1..λk in the batches.
    latent_dim : int
        Latent size (paper: 30, equal to k).
    n_vertices : int, optional
        Vertices (mesh mode) or points (point-cloud mode) per shape, as produced by the
        decoder; filled in from the datamodule by :func:`spec2shape.training.train`.
    dim : int
        Coordinate dimension (3, or 2 for planar shapes).
    alpha : float
        Weight α of ℓ_λ (paper: 1e-4).
    use_rho : bool
        ``False`` is the paper's "without ρ" ablation: no ρ network, no ρ term.
    weight_l2 : float
        Coefficient of ``Σ ‖W‖²_F`` over the weight matrices of all linear / 1×1-conv layers
        (biases and batch norm excluded), added to the training loss. Default 0: the
        authors' code declares a Keras ``l2(0.01)`` kernel regulariser but its custom
        ``GradientTape`` loop never adds ``model.losses`` to the objective, so the penalty
        it actually trains with is zero; and with ℓ_X in squared length units (≈1e-5 for
        faces in metres) 0.01·Σ‖W‖² would dominate the objective by orders of magnitude.
    recon : {"mse", "chamfer"}
        Reconstruction loss (see the module docstring).
    loss_reduction : {"authors", "mean"}
        How the terms are reduced (module docstring): the authors' code (default) or the
        paper's printed equations.
    chamfer_squared : bool
        ``recon="chamfer"``: squared nearest-neighbour distances (default False = the
        authors' plain distances).
    objective_unit : str or None
        Length unit of the objective (``"m"`` default, as the authors); the data's unit comes
        from the dataset file via :meth:`set_length_unit`. None: the data's own unit.
    standardize_spectrum : bool
        ρ predicts standardised eigenvalues (default) or raw ones (the authors').
    rho_output_unit : {"objective", "data"}
        Unit of ρ's raw output when ``standardize_spectrum=False``: 1/objective_unit² (default,
        the authors': m⁻²) or 1/data_unit² — how models trained before this option existed
        read it (a fixed ×1/c² output gain for cm data); their weights load with "data"
        (:meth:`load_state_dict`), so they keep predicting what they were trained to.
    batch_reduction : {"mean", "sum"}
        Per-shape terms averaged over the batch (default) or summed (the authors'
        ``GradientTape`` differentiates the sum of their per-sample losses): ℓ is B times
        larger, which with Adam changes only the weight of its ε. The logged ``*/loss`` is ℓ
        as optimised; ``recon``, ``pi``, ``rho`` stay per-shape batch means. Under Chamfer +
        "authors" the spectral terms are already summed and the Chamfer term is a batch mean
        in their script too, so "sum" changes nothing there.
    grad_norm_every : int
        Log the per-term encoder gradient norms every this many training steps (0: never).
    detach_latent : bool
        Stop the gradient of ℓ_λ into the encoder (ablation; default ``False`` = paper).
    shape_normalization : {"vertex", "global", "unit", "none"}
        Coordinate normalisation of E's input and D's output (module docstring; default
        "vertex", as ``conf/model/mesh_mlp.yaml``; "unit": raw coordinates in
        ``objective_unit``, the authors'); "vertex" needs ``n_vertices``.

    Notes
    -----
    Batches are dicts with ``"vertices"`` (B, n, d) or ``"points"`` (B, p, d) float32,
    ``"evals"`` (B, k) float32 and ``"index"`` (B,) int64. A non-finite loss raises
    ``FloatingPointError`` naming the term, the stage, epoch, batch index and dataset rows.
    """

    def __init__(
        self,
        encoder: Mapping,
        decoder: Mapping,
        pi: Mapping,
        rho: Mapping | None = None,
        optimizer: Mapping | None = None,
        scheduler: Mapping | None = None,
        k: int = 30,
        latent_dim: int = 30,
        n_vertices: int | None = None,
        dim: int = 3,
        alpha: float = 1e-4,
        use_rho: bool = True,
        weight_l2: float = 0.0,
        recon: str = "mse",
        detach_latent: bool = False,
        shape_normalization: str = "vertex",
        loss_reduction: str = "authors",
        chamfer_squared: bool = False,
        objective_unit: str | None = "m",
        standardize_spectrum: bool = True,
        grad_norm_every: int = 50,
        rho_output_unit: str = "objective",
        batch_reduction: str = "mean",
    ):
        super().__init__()
        encoder, decoder, pi, rho = _plain(encoder), _plain(decoder), _plain(pi), _plain(rho)
        optimizer, scheduler = _plain(optimizer), _plain(scheduler)
        if recon not in _RECON:
            raise InputError(f"model.recon must be one of {_RECON}, got {recon!r}.")
        if alpha < 0 or weight_l2 < 0:
            raise InputError(
                f"model.alpha and model.weight_l2 must be >= 0, got {alpha} and {weight_l2}."
            )
        if shape_normalization not in _SHAPE_NORMALIZATION:
            raise InputError(
                f"model.shape_normalization must be one of {_SHAPE_NORMALIZATION}, got "
                f"{shape_normalization!r}."
            )
        if loss_reduction not in _REDUCTIONS:
            raise InputError(
                f"model.loss_reduction must be one of {_REDUCTIONS}, got {loss_reduction!r}."
            )
        if rho_output_unit not in _RHO_UNITS:
            raise InputError(
                f"model.rho_output_unit must be one of {_RHO_UNITS}, got {rho_output_unit!r}."
            )
        if batch_reduction not in _BATCH_REDUCTIONS:
            raise InputError(
                f"model.batch_reduction must be one of {_BATCH_REDUCTIONS}, got "
                f"{batch_reduction!r}."
            )
        if objective_unit is not None:
            length_unit_metres(objective_unit, "model.objective_unit")
        if shape_normalization == "vertex" and n_vertices is None:
            raise InputError("model.shape_normalization='vertex' needs model.n_vertices.")
        if use_rho and rho is None:
            raise InputError("model.use_rho=true needs a model.rho config (or set use_rho=false).")
        self.save_hyperparameters()

        self.encoder = hydra.utils.instantiate(encoder)
        self.decoder = hydra.utils.instantiate(decoder)
        self.pi = hydra.utils.instantiate(pi)
        # No ρ parameters at all in the ablation (not merely an unused module).
        self.rho = hydra.utils.instantiate(rho) if use_rho else None
        # A fitting encoder (models.components.smal) decodes with the model's decoder.
        if isinstance(self.encoder, DecoderAttached):
            self.encoder.attach_decoder(self.decoder)
        self._check_interfaces()

        # Per-eigenvalue statistics of the training spectra (see module docstring).
        self.register_buffer("spectrum_mean", torch.zeros(k))
        self.register_buffer("spectrum_std", torch.ones(k))
        # Training-set coordinate statistics (see module docstring).
        rows = n_vertices if shape_normalization == "vertex" else 1
        self.register_buffer("shape_offset", torch.zeros(rows, dim))
        self.register_buffer("shape_scale", torch.ones(()))
        # Objective length units per data length unit (set_length_unit; 1 until known).
        self.register_buffer("length_scale", torch.ones((), dtype=torch.float64))
        # rho_output_unit, stored with the weights: a state dict without it was written
        # before the option existed (raw ρ then read in the data's unit; load_state_dict).
        self.register_buffer(_RHO_UNIT_KEY, torch.tensor(rho_output_unit == "objective"))

    # ------------------------------------------------------------------ construction
    def _check_interfaces(self) -> None:
        hp = self.hparams
        expected = {
            ("encoder", "latent_dim"): hp.latent_dim,
            ("decoder", "latent_dim"): hp.latent_dim,
            ("decoder", "dim"): hp.dim,
            ("pi", "in_features"): hp.k,
            ("pi", "out_features"): hp.latent_dim,
            ("rho", "in_features"): hp.latent_dim,
            ("rho", "out_features"): hp.k,
        }
        if hp.n_vertices is not None:
            expected["decoder", "n_vertices"] = hp.n_vertices
        for (net, attr), want in expected.items():
            module = getattr(self, net)
            got = getattr(module, attr, want) if module is not None else want
            if got != want:
                raise InputError(
                    f"model.{net}.{attr}={got} does not match the model's {want} "
                    f"(model.k={hp.k}, model.latent_dim={hp.latent_dim}, "
                    f"model.n_vertices={hp.n_vertices}, model.dim={hp.dim}); interpolate it "
                    "from the model config (e.g. ${..latent_dim}) instead of hard-coding it."
                )

    def set_spectrum_stats(self, evals: np.ndarray | torch.Tensor) -> None:
        """Set ρ's output standardisation from training eigenvalues.

        Parameters
        ----------
        evals : array, shape (N, K) with K >= k, N >= 2
            Training-set eigenvalues λ1..λK; the first k columns are used.
        """
        e = torch.as_tensor(np.asarray(evals, dtype=np.float64)[:, : self.hparams.k])
        if e.ndim != 2 or e.shape[0] < 2 or e.shape[1] != self.hparams.k:
            raise InputError(
                f"training eigenvalues must be (N >= 2, K >= {self.hparams.k}), got "
                f"{tuple(np.shape(evals))}."
            )
        if not torch.isfinite(e).all():
            raise InputError(
                "training eigenvalues contain NaN/inf (were the spectra computed? run "
                "data_prep/compute_spectra.py on the dataset file)."
            )
        std = e.std(dim=0)
        # A constant eigenvalue (std 0) keeps unit scale instead of collapsing ρ's output.
        std = torch.where(std > 1e-12 * e.abs().mean(dim=0).clamp_min(1e-30), std, 1.0)
        self.spectrum_mean.copy_(e.mean(dim=0))
        self.spectrum_std.copy_(std)

    def set_shape_stats(self, shapes: np.ndarray | torch.Tensor) -> None:
        """Set the coordinate normalisation of E and D from training shapes.

        Parameters
        ----------
        shapes : array, shape (N, n, d), N >= 2
            Training vertices (or points) in the data's length units.
        """
        mode = self.hparams.shape_normalization
        if mode in ("none", "unit"):  # no statistics ("unit": set_length_unit sets the scale)
            return
        x = torch.as_tensor(np.asarray(shapes), dtype=torch.float64)
        if x.ndim != 3 or x.shape[0] < 2 or x.shape[2] != self.hparams.dim:
            raise InputError(
                f"training shapes must be (N >= 2, n, {self.hparams.dim}), got {tuple(x.shape)}."
            )
        if mode == "vertex" and x.shape[1] != self.shape_offset.shape[0]:
            raise InputError(
                f"training shapes have {x.shape[1]} vertices, the model {self.hparams.n_vertices}."
            )
        offset = x.mean(dim=0) if mode == "vertex" else x.mean(dim=(0, 1))[None]
        # RMS deviation per coordinate; a constant data set keeps unit scale.
        scale = (x - offset).pow(2).mean().sqrt()
        self.shape_offset.copy_(offset)
        self.shape_scale.copy_(scale if scale > 0 else torch.ones(()))

    def set_length_unit(self, data_unit: str) -> None:
        """Declare the data's length unit (``"m"``, ``"cm"``, ...): the objective is then
        computed in ``objective_unit`` (module docstring). Stored in the checkpoint."""
        metres = length_unit_metres(data_unit, "dataset length_unit")
        target = self.hparams.objective_unit
        scale = 1.0 if target is None else metres / length_unit_metres(target)
        self.length_scale.fill_(scale)
        if self.hparams.shape_normalization == "unit":
            # E sees x · c (objective units), D's output is divided by c.
            self.shape_scale.fill_(1.0 / scale)

    def setup(self, stage: str) -> None:
        if stage != "fit":
            return
        dm = getattr(self.trainer, "datamodule", None)
        if dm is not None and hasattr(dm, "train_evals") and hasattr(dm, "train_shapes"):
            self.set_shape_stats(dm.train_shapes())
            # A fixed (parametric) decoder, e.g. models.components.linear, is fitted here.
            if isinstance(self.decoder, FittedToData):
                self.decoder.fit_to_data(
                    dm, self.shape_offset, self.shape_scale, encoder=self.encoder
                )
            if self.rho is not None and self.hparams.standardize_spectrum:
                self.set_spectrum_stats(dm.train_evals())
            if hasattr(dm, "length_unit"):
                self.set_length_unit(dm.length_unit)
                log.info(
                    "data in %s, objective in %s (length scale %g)",
                    dm.length_unit,
                    self.hparams.objective_unit or dm.length_unit,
                    float(self.length_scale),
                )
            if isinstance(self.pi, FittedToCodes):
                self._fit_pi_to_codes(dm)
        elif bool((self.spectrum_mean == 0).all()) and bool((self.shape_scale == 1).all()):
            log.warning(
                "no datamodule with train_evals()/train_shapes(): shapes and spectra are not "
                "normalised (call set_shape_stats / set_spectrum_stats before fitting)."
            )

    @torch.no_grad()
    def _fit_pi_to_codes(self, dm) -> None:
        """Fit π's closed-form part to the fixed encoder's codes of the training shapes
        (eigenvalues in the objective's unit, as :meth:`_pi` feeds π)."""
        if any(p.requires_grad for p in self.encoder.parameters()):
            raise InputError(
                f"model.pi ({type(self.pi).__name__}) is fitted to the encoder's codes when "
                "training starts, so it needs a fixed encoder (model=recommended uses the PCA "
                "latent: model/encoder=linear, model/decoder=linear)."
            )
        shapes = torch.as_tensor(np.asarray(dm.train_shapes()), dtype=self.dtype)
        codes = self._encode(shapes.to(self.device)).double().cpu().numpy()
        evals = np.asarray(dm.train_evals(), dtype=np.float64) * float(self.length_scale) ** -2
        name = self.pi.group_label
        groups = dm.train_labels(name) if name and hasattr(dm, "train_labels") else None
        if name and groups is None:
            log.info("π ridge map: no labels/%s in the data; random CV folds", name)
        if self.pi.remeshed_rows:
            from spec2shape.models.components.ridge_map import with_remeshed_rows

            # Training on the perturbation re-meshing causes: each re-meshed training shape's
            # spectrum is one more row, paired with its source shape's code (and group).
            extra, source = (
                dm.train_variant_evals()
                if hasattr(dm, "train_variant_evals")
                else (np.zeros((0, evals.shape[1])), np.zeros(0, np.int64))
            )
            log.info("π ridge map: %d re-meshed training spectra added to its rows", len(extra))
            evals, codes, groups = with_remeshed_rows(
                evals, codes, groups, extra * float(self.length_scale) ** -2, source
            )
        self.pi.fit_to_codes(evals, codes, groups)

    @torch.no_grad()
    def _select_pi_blend(self) -> None:
        """Choose π's residual blend (:class:`BlendedResidual`) on the validation split: the
        β of :data:`~spec2shape.models.components.ridge_map.BLENDS` with the lowest mean
        shape-from-spectrum error, ties to the smaller β; logged as ``val/pi_blend``."""
        from spec2shape.models.components.ridge_map import BLENDS

        dm = getattr(self.trainer, "datamodule", None)
        if dm is None or not hasattr(dm, "split_evals") or getattr(dm, "mode", "mesh") != "mesh":
            return
        try:
            lam = torch.as_tensor(dm.split_evals("val"), dtype=self.dtype, device=self.device)
            x = torch.as_tensor(dm.split_shapes("val"), dtype=self.dtype, device=self.device)
        except InputError:
            return  # no validation split: β stays as it is
        if len(lam) == 0:
            return
        was_training = self.pi.training
        self.pi.eval()
        errors = {}
        for beta in BLENDS:
            self.pi.set_blend(beta)
            errors[beta] = float(self.reconstruction_error(self.shape_from_spectrum(lam), x).mean())
        self.pi.train(was_training)
        best = min(BLENDS, key=lambda b: errors[b])
        self.pi.set_blend(best)
        self.log("val/pi_blend", best, on_epoch=True, batch_size=len(lam))

    def on_validation_epoch_start(self) -> None:
        if isinstance(self.pi, BlendedResidual) and self.pi.has_residual:
            self._select_pi_blend()

    # ------------------------------------------------------------------ inference API
    def _as_input(self, x: Any) -> torch.Tensor:
        return torch.as_tensor(x, dtype=self.dtype, device=self.device)

    def _encode(self, x: torch.Tensor, rows: torch.Tensor | None = None) -> torch.Tensor:
        x = (x - self.shape_offset) / self.shape_scale
        if rows is not None and getattr(self.encoder, "accepts_rows", False):
            # Parametric latents with stored per-shape parameters (the batch's file rows).
            return self.encoder(x, rows=rows)
        return self.encoder(x)

    def _decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.shape_offset + self.shape_scale * self.decoder(z)

    def encode(self, shapes: torch.Tensor) -> torch.Tensor:
        """E: ``(B, n, d)`` vertices or points → ``(B, latent_dim)`` latent codes."""
        return self._encode(self._as_input(shapes))

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """D: ``(B, latent_dim)`` → ``(B, n_vertices, d)``."""
        return self._decode(self._as_input(z))

    def spectrum_to_latent(self, evals: torch.Tensor) -> torch.Tensor:
        """π: ``(B, k)`` eigenvalues λ1..λk → ``(B, latent_dim)``."""
        return self._pi(self._as_input(evals))

    def _pi(self, evals: torch.Tensor) -> torch.Tensor:
        # π sees eigenvalues in the objective's unit, so its input batch norm (whose eps is
        # not scale-free) behaves the same whatever the storage unit.
        return self.pi(evals * self.length_scale.to(evals.dtype) ** -2)

    def latent_to_spectrum(self, z: torch.Tensor) -> torch.Tensor:
        """ρ: ``(B, latent_dim)`` → ``(B, k)`` eigenvalues in the dataset's units."""
        if self.rho is None:
            raise RuntimeError(
                "this model was trained without rho (model.use_rho=false); it cannot map "
                "latent codes or shapes to spectra."
            )
        z = self._as_input(z)
        if self._rho_in_data_unit:
            return self.spectrum_mean + self.spectrum_std * self.rho(z)
        out = self.rho(z)  # the authors' raw output, 1/objective_unit²
        return out * self.length_scale.to(out.dtype) ** 2  # → 1/data_unit²

    @property
    def _rho_in_data_unit(self) -> bool:
        """Standardised ρ (``mean + std ⊙ ρ_net(z)``, statistics in data units) or legacy raw
        ρ (``rho_output_unit="data"``); else raw ρ_net emits 1/objective_unit² (m⁻²)."""
        return bool(self.hparams.standardize_spectrum) or self.hparams.rho_output_unit == "data"

    def _rho_residual(self, z: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
        """ρ(z) − λ in 1/objective_unit², (B, k); λ in data units. In data-unit mode the
        arithmetic is the pre-issue-29 one, operation for operation (same float rounding)."""
        inv_c2 = self.length_scale.to(lam.dtype) ** -2
        if self._rho_in_data_unit:
            return (self.latent_to_spectrum(z) - lam) * inv_c2
        return self.rho(z) - lam * inv_c2

    def shape_from_spectrum(self, evals: torch.Tensor) -> torch.Tensor:
        """D∘π: ``(B, k)`` eigenvalues → ``(B, n_vertices, d)`` shapes.

        Call ``model.eval()`` first (batch norm then uses its running statistics, so the
        result of each row is independent of the others and ``B = 1`` works).
        """
        return self.decode(self.spectrum_to_latent(evals))

    def spectrum_from_shape(self, shapes: torch.Tensor) -> torch.Tensor:
        """ρ∘E: ``(B, n, d)`` shapes → ``(B, k)`` eigenvalues (``model.eval()`` first)."""
        return self.latent_to_spectrum(self.encode(shapes))

    def forward(self, shapes: torch.Tensor) -> torch.Tensor:
        """Autoencoding ``D(E(X))``, ``(B, n, d) → (B, n_vertices, d)``."""
        return self.decode(self.encode(shapes))

    # ------------------------------------------------------------------ losses
    def reconstruction_error(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Per-shape reconstruction error in the data's units, shape (B,).

        ``recon="mse"``: mean over vertices of the squared Euclidean distance (length²);
        ``recon="chamfer"``: symmetric Chamfer distance, unsquared nearest-neighbour
        distances (length) unless ``chamfer_squared`` (length²).
        """
        if self.hparams.recon == "mse":
            if pred.shape != target.shape:
                raise InputError(
                    f"recon='mse' needs outputs and targets in correspondence, got "
                    f"{tuple(pred.shape)} vs {tuple(target.shape)}; use recon='chamfer'."
                )
            return ((pred - target) ** 2).sum(dim=-1).mean(dim=-1)
        return chamfer_distance(
            pred, target, reduction="none", squared=self.hparams.chamfer_squared
        )

    def _recon_objective(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """ℓ_X per shape (B,), in the objective's unit and reduction (module docstring)."""
        hp = self.hparams
        error = self.reconstruction_error(pred, target)
        squared = hp.recon == "mse" or hp.chamfer_squared
        error = error * self.length_scale.to(error.dtype) ** (2 if squared else 1)
        if hp.recon == "mse" and hp.loss_reduction == "authors":
            # (1/n) Σ_v ‖·‖²  →  Σ_v (1/d) ‖·‖²
            error = error * (target.shape[1] / target.shape[2])
        return error

    def spectral_weight(self, batch_size: int) -> float:
        """The factor of the batch mean of ℓ_π + ℓ_ρ in ℓ: α, or α·B for Chamfer under
        "authors" or with ``batch_reduction="sum"``."""
        hp = self.hparams
        summed = hp.batch_reduction == "sum"
        if summed or (hp.recon == "chamfer" and hp.loss_reduction == "authors"):
            return hp.alpha * batch_size
        return hp.alpha

    def recon_weight(self, batch_size: int) -> float:
        """The factor of the batch mean of ℓ_X in ℓ: 1, or B with ``batch_reduction="sum"``
        (except Chamfer under "authors": the authors' Chamfer is a batch mean)."""
        hp = self.hparams
        if hp.batch_reduction != "sum":
            return 1.0
        if hp.recon == "chamfer" and hp.loss_reduction == "authors":
            return 1.0
        return float(batch_size)

    def l2_penalty(self) -> torch.Tensor:
        """``Σ ‖W‖²_F`` over the weights of every linear / 1×1-conv layer (scalar)."""
        weights = [m.weight for m in self.modules() if isinstance(m, nn.Linear | nn.Conv1d)]
        return torch.stack([(w**2).sum() for w in weights]).sum()

    def _losses(self, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        hp = self.hparams
        x, lam = batch_shapes(batch)[0], batch["evals"]
        if lam.ndim != 2 or lam.shape[1] != hp.k:
            raise InputError(
                f"batch 'evals' has shape {tuple(lam.shape)} but the model uses k={hp.k} "
                "eigenvalues; set data.k to model.k (the default config interpolates it)."
            )
        z = self._encode(x, batch.get("index"))
        terms = {"recon": self._recon_objective(self._decode(z), x).mean()}
        z_target = z.detach() if hp.detach_latent else z
        per = hp.latent_dim if hp.loss_reduction == "authors" else hp.k
        terms["pi"] = ((self._pi(lam) - z_target) ** 2).sum(dim=-1).mean() / per
        if self.rho is not None:
            residual = self._rho_residual(z_target, lam)
            terms["rho"] = (residual**2).sum(dim=-1).mean() / hp.k
        terms["lambda"] = sum(terms[t] for t in ("pi", "rho") if t in terms)
        b = x.shape[0]
        terms["loss"] = (
            self.recon_weight(b) * terms["recon"] + self.spectral_weight(b) * terms["lambda"]
        )
        if hp.weight_l2 > 0 and self.training:
            terms["l2"] = hp.weight_l2 * self.l2_penalty()
            terms["loss"] = terms["loss"] + terms["l2"]
        return terms

    def encoder_gradient_norms(
        self, terms: Mapping[str, torch.Tensor], batch_size: int
    ) -> dict[str, torch.Tensor]:
        """‖∂(w_t ℓ_t)/∂θ_E‖ for t in recon, pi, rho: the gradient each term, weighted as in
        ℓ, sends into the encoder's parameters θ_E (the graph is kept for the backward).
        Empty for an encoder without trainable parameters (a fixed linear model)."""
        params = [p for p in self.encoder.parameters() if p.requires_grad]
        if not params:
            return {}
        weight = self.spectral_weight(batch_size)
        norms = {}
        for name, w in (("recon", self.recon_weight(batch_size)), ("pi", weight), ("rho", weight)):
            if name not in terms or not terms[name].requires_grad:
                continue
            grads = torch.autograd.grad(
                w * terms[name], params, retain_graph=True, allow_unused=True
            )
            squares = [g.pow(2).sum() for g in grads if g is not None]
            norms[name] = torch.stack(squares).sum().sqrt() if squares else torch.zeros(())
        return norms

    def _check_finite(self, terms, batch, batch_idx: int, stage: str) -> None:
        # One device→host sync per step; the per-term diagnosis runs only on failure.
        if bool(torch.isfinite(terms["loss"])):
            return
        bad = {name: float(v.detach()) for name, v in terms.items() if not torch.isfinite(v)}
        inputs = [
            key
            for key in ("vertices", "points", "evals")
            if key in batch and not bool(torch.isfinite(batch[key]).all())
        ]
        rows = batch["index"].tolist() if "index" in batch else "unknown"
        hint = (
            f"the input batch itself holds NaN/inf in {inputs} (check the dataset file)"
            if inputs
            else "the inputs are finite, so training diverged (lower the learning rate or "
            "check the data scale)"
        )
        raise FloatingPointError(
            f"non-finite loss in {stage} at epoch {self.current_epoch}, batch {batch_idx}: "
            f"term(s) {bad}; dataset rows {rows}; {hint}."
        )

    # ------------------------------------------------------------------ Lightning hooks
    def training_step(self, batch, batch_idx: int) -> torch.Tensor | None:
        n = batch["evals"].shape[0]
        if n < 2:
            # Batch norm cannot normalise a single sample in training mode; Lightning skips
            # the optimiser step when training_step returns None.
            rank_zero_warn(
                f"skipping training batch {batch_idx} of size {n}: batch norm needs >= 2 "
                "samples (use drop_last=True for the training dataloader)."
            )
            return None
        terms = self._losses(batch)
        self._check_finite(terms, batch, batch_idx, "train")
        every = int(self.hparams.grad_norm_every or 0)
        if every > 0 and self.global_step % every == 0:
            norms = self.encoder_gradient_norms(terms, n)
            tiny = torch.finfo(torch.float32).tiny
            for name in ("pi", "rho"):
                if name in norms and "recon" in norms:
                    norms[f"{name}_over_recon"] = norms[name] / norms["recon"].clamp_min(tiny)
            # Straight to the loggers: self.log(on_step) only writes every log_every_n_steps.
            metrics = {f"train/grad_encoder/{k}": float(v) for k, v in norms.items()}
            for logger in self.loggers:
                logger.log_metrics(metrics, step=self.global_step)
        # Per-step curve for the total only; every term as an epoch mean (each self.log
        # costs host time per step, which counts for small models on CPU).
        for name, value in terms.items():
            self.log(
                f"train/{name}",
                value.detach(),
                on_step=name == "loss",
                on_epoch=True,
                batch_size=n,
                prog_bar=name == "loss",
                sync_dist=True,  # DDP: epoch means over all ranks' shapes, not rank 0's
            )
        return terms["loss"]

    def _eval_step(self, batch, batch_idx: int, stage: str) -> dict[str, torch.Tensor]:
        x, lam = batch_shapes(batch)[0], batch["evals"]
        terms = self._losses(batch)
        self._check_finite(terms, batch, batch_idx, stage)
        terms["sfs_error"] = self.reconstruction_error(self.shape_from_spectrum(lam), x).mean()
        if self.rho is not None:
            # Σ_i |λ̂_i − λ_i| / λ_i per shape (λ1..λk > 0), mean over the batch.
            # ρ(E(X)), E given the batch's file rows as in the loss.
            rel = (self.latent_to_spectrum(self._encode(x, batch.get("index"))) - lam).abs() / lam
            terms["spectrum_error"] = rel.sum(dim=-1).mean()
        for name, value in terms.items():
            self.log(
                f"{stage}/{name}",
                value,
                on_epoch=True,
                batch_size=lam.shape[0],
                sync_dist=True,
                prog_bar=name == "sfs_error",
            )
        return terms

    def validation_step(self, batch, batch_idx: int) -> None:
        terms = self._eval_step(batch, batch_idx, "val")
        # Separate tags for the TensorBoard hparams tab (declared in on_train_start).
        self.log(
            "hp/sfs_error", terms["sfs_error"], batch_size=batch["evals"].shape[0], sync_dist=True
        )

    def test_step(self, batch, batch_idx: int) -> None:
        self._eval_step(batch, batch_idx, "test")

    def load_state_dict(self, state_dict: Mapping[str, Any], strict: bool = True, assign=False):
        """``nn.Module.load_state_dict``; a state dict from before ``rho_output_unit`` existed
        (no ``raw_spectrum_in_objective_unit`` entry) loads as ``rho_output_unit="data"`` when
        ρ is raw, which is how that model was trained (class docstring)."""
        if _RHO_UNIT_KEY not in state_dict:
            legacy = bool(self.hparams.standardize_spectrum)  # standardised: unit-free anyway
            state_dict = {**state_dict, _RHO_UNIT_KEY: torch.tensor(legacy)}
        result = super().load_state_dict(state_dict, strict=strict, assign=assign)
        in_objective = bool(getattr(self, _RHO_UNIT_KEY))
        self.hparams.rho_output_unit = "objective" if in_objective else "data"
        return result

    def on_train_start(self) -> None:
        from pytorch_lightning.loggers import TensorBoardLogger

        for logger in self.loggers:
            if isinstance(logger, TensorBoardLogger):
                logger.log_hyperparams(self.hparams, {"hp/sfs_error": float("nan")})

    def configure_optimizers(self):
        cfg = self.hparams.optimizer or _DEFAULT_OPTIMIZER
        optimizer = hydra.utils.instantiate(cfg, _partial_=True)(params=self.parameters())
        if self.hparams.scheduler is None:
            return optimizer
        scheduler = hydra.utils.instantiate(self.hparams.scheduler, _partial_=True)(
            optimizer=optimizer
        )
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss"},
        }
