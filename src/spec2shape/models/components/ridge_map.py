"""π as a ridge map plus a learnt residual: the spectral map of the recommended model.

    π(λ) = b + a W + β · r(a),      a = (t(λ) − μ) / σ

* ``t`` — an input transform of the eigenvalues: ``"inv_sqrt"`` (default) ``λ^{-1/2}``, a
  length (λ scales as 1/length², so a uniform scaling of the shape moves every feature by
  the same factor, as it moves the coordinates); ``"log"``; ``"none"``. μ, σ are the training
  features' mean and standard deviation.
* ``b + a W`` — closed-form ridge regression of the training latent codes E(X) on ``a``
  (:mod:`spec2shape.baselines.ridge`), fitted once when training starts
  (:meth:`RidgeResidualMap.fit_to_codes`, called by ``SpectralAutoencoder.setup``; the
  encoder must then be fixed, e.g. the PCA latent of ``components/linear.py``). The weight is
  chosen by leave-one-group-out cross-validation over the training rows (the groups of
  ``group_label``, e.g. the identities; K random folds without them). With
  ``remeshed_rows`` the model adds one row per re-meshed training shape (the file's
  ``variants/*`` whose source trains), its spectrum paired with the source's code: the map
  is then fitted, and its weight cross-validated, on the eigenvalue perturbations that
  re-meshing causes — training on the noise a re-meshed input brings, in closed form. With
  ``per_component`` each latent coordinate (column of W) takes its own weight by the same
  CV (:func:`~spec2shape.baselines.ridge.select_weight_per_target`): a capacity control per
  code, e.g. stronger shrinkage of the codes the spectrum barely determines.
* ``r`` — an MLP (tanh) whose last layer starts at zero, trained on the π loss like any π:
  it learns what the linear map misses. In training mode β = 1; in evaluation mode β is the
  *blend*, chosen by the model on the validation split at every validation epoch
  (``SpectralAutoencoder._select_pi_blend``) from :data:`BLENDS`, so β = 0 — the ridge map
  alone — is kept when the residual does not generalise.

Shapes: ``(B, in_features)`` eigenvalues (> 0 for "inv_sqrt" / "log") →
``(B, out_features)``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from spec2shape.baselines.ridge import (
    RIDGE_WEIGHTS,
    ridge_design,
    select_weight_grouped,
    select_weight_per_target,
)
from spec2shape.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["BLENDS", "TRANSFORMS", "RidgeResidualMap", "with_remeshed_rows"]

TRANSFORMS = ("inv_sqrt", "log", "none")
# Residual blends β tried on the validation split (0: the ridge map alone).
BLENDS = (0.0, 0.25, 0.5, 0.75, 1.0)


def _transform(evals: torch.Tensor, kind: str) -> torch.Tensor:
    if kind == "none":
        return evals
    if bool((evals <= 0).any()):
        raise InputError(
            f"π (transform={kind!r}) needs eigenvalues > 0, got min {float(evals.min()):g}; "
            "are λ0 = 0 or failed spectra in the input? (set model.pi.transform=none)."
        )
    return evals.rsqrt() if kind == "inv_sqrt" else evals.log()


def with_remeshed_rows(evals, codes, groups, remeshed_evals, source):
    """The fitting rows of ``remeshed_rows``: the training rows followed by one row per
    re-meshed training shape — its spectrum ``remeshed_evals[i]`` with the code and group of
    its source, training row ``source[i]``.

    Shapes: ``evals`` (N, k), ``codes`` (N, m), ``groups`` (N,) or None, ``remeshed_evals``
    (M, k), ``source`` (M,) int → (N + M, k), (N + M, m), (N + M,) or None.
    """
    source = np.asarray(source, dtype=np.int64)
    codes = np.asarray(codes)
    stacked = (np.concatenate([evals, remeshed_evals]), np.concatenate([codes, codes[source]]))
    if groups is None:
        return (*stacked, None)
    groups = np.asarray(groups)
    return (*stacked, np.concatenate([groups, groups[source]]))


class RidgeResidualMap(nn.Module):
    """π = ridge map + blended MLP residual (module docstring).

    Parameters
    ----------
    in_features, out_features : int
        k eigenvalues → latent_dim.
    transform : {"inv_sqrt", "log", "none"}
    hidden : sequence of int
        Hidden widths of the residual MLP (tanh).
    residual : bool
        False: π is the ridge map alone (the ablation; no residual parameters).
    group_label : str or None
        Name of the dataset's ``labels/`` field whose values group the training rows for the
        weight's cross-validation (e.g. ``"identity"``); None, or a file without it: random
        folds.
    cv_folds, cv_seed : int
        The random folds.
    remeshed_rows : bool
        Fit on the re-meshed training shapes' spectra too (module docstring); a file without
        them leaves the fit as without.
    per_component : bool
        One CV-chosen weight per latent coordinate instead of one for all.
    weights : sequence of float
        Relative ridge weights tried (default the ridge baseline's grid).
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        transform: str = "inv_sqrt",
        hidden: Sequence[int] = (256, 256),
        residual: bool = True,
        group_label: str | None = "identity",
        cv_folds: int = 5,
        cv_seed: int = 0,
        weights: Sequence[float] = RIDGE_WEIGHTS,
        remeshed_rows: bool = False,
        per_component: bool = False,
    ):
        super().__init__()
        if transform not in TRANSFORMS:
            raise InputError(f"model.pi.transform must be one of {TRANSFORMS}, got {transform!r}.")
        self.in_features, self.out_features = int(in_features), int(out_features)
        self.transform, self.group_label = transform, group_label
        self.remeshed_rows, self.per_component = bool(remeshed_rows), bool(per_component)
        self.cv_folds, self.cv_seed, self.weights = int(cv_folds), int(cv_seed), tuple(weights)
        k, m = self.in_features, self.out_features
        self.register_buffer("feature_mean", torch.zeros(k))
        self.register_buffer("feature_std", torch.ones(k))
        self.register_buffer("weight", torch.zeros(k, m))
        self.register_buffer("bias", torch.zeros(m))
        # the relative weight(s) chosen: one, or one per latent coordinate
        shape = (m,) if self.per_component else ()
        self.register_buffer("ridge_weight", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("blend", torch.ones(()))
        self.register_buffer("fitted", torch.tensor(False))
        self.residual_net: nn.Sequential | None = None
        if residual:
            layers: list[nn.Module] = []
            width = k
            for w in map(int, hidden):
                layers += [nn.Linear(width, w), nn.Tanh()]
                width = w
            layers.append(nn.Linear(width, m))
            nn.init.zeros_(layers[-1].weight)
            nn.init.zeros_(layers[-1].bias)
            self.residual_net = nn.Sequential(*layers)

    def features(self, evals: torch.Tensor) -> torch.Tensor:
        """``a = (t(λ) − μ) / σ``, (B, k)."""
        if evals.ndim != 2 or evals.shape[1] != self.in_features:
            raise InputError(
                f"RidgeResidualMap expects (B, {self.in_features}) eigenvalues, got "
                f"{tuple(evals.shape)}."
            )
        return (_transform(evals, self.transform) - self.feature_mean) / self.feature_std

    def forward(self, evals: torch.Tensor) -> torch.Tensor:
        if not bool(self.fitted):
            raise RuntimeError(
                "RidgeResidualMap has no ridge map yet: it is fitted from the training data "
                "when training starts (SpectralAutoencoder.setup), or loaded from a checkpoint."
            )
        a = self.features(evals)
        out = self.bias + a @ self.weight
        if self.residual_net is None:
            return out
        beta = 1.0 if self.training else self.blend
        return out + beta * self.residual_net(a)

    @property
    def has_residual(self) -> bool:
        """Whether there is a residual MLP (``residual=True``)."""
        return self.residual_net is not None

    def set_blend(self, beta: float) -> None:
        """β, the residual's weight in evaluation mode."""
        self.blend.fill_(float(beta))

    @torch.no_grad()
    def fit_to_codes(self, evals, codes, groups=None) -> None:
        """Fit the ridge map of ``codes`` on the transformed ``evals``.

        Parameters
        ----------
        evals : array_like, shape (N, k)
            Training eigenvalues, in the unit π receives (the objective's).
        codes : array_like, shape (N, latent_dim)
            The training shapes' latent codes E(X).
        groups : array_like, shape (N,), optional
            CV groups (see the class docstring).
        """
        lam = torch.as_tensor(np.asarray(evals), dtype=torch.float64)
        z = np.asarray(codes, dtype=np.float64)
        if (
            lam.ndim != 2
            or lam.shape[1] != self.in_features
            or z.shape
            != (
                len(lam),
                self.out_features,
            )
        ):
            raise InputError(
                f"π ridge fit: need (N, {self.in_features}) eigenvalues and (N, "
                f"{self.out_features}) codes, got {tuple(lam.shape)} and {z.shape}."
            )
        f = _transform(lam, self.transform).numpy()
        if groups is not None and len(np.unique(groups)) < 2:
            groups = None  # one group cannot be held out: random folds instead
        cv = {"n_folds": self.cv_folds, "seed": self.cv_seed}
        if self.per_component:
            best, column_errors = select_weight_per_target(f, z, groups, self.weights, **cv)
            error = float(column_errors.sum())
        else:
            best, errors = select_weight_grouped(f, z, groups, self.weights, **cv)
            error = errors[best]
        design = ridge_design(f, z)
        w = design.n_rows * np.asarray(best)
        self.feature_mean.copy_(torch.as_tensor(design.mean))
        self.feature_std.copy_(torch.as_tensor(design.std))
        self.weight.copy_(torch.as_tensor(design.coef(w)))
        self.bias.copy_(torch.as_tensor(design.target_mean))
        self.ridge_weight.copy_(torch.as_tensor(best, dtype=torch.float64))
        self.fitted.fill_(True)
        log.info(
            "π ridge map on %d rows: weight N·%s by %s CV (error %.4g)",
            len(f),
            f"[{np.min(best):g} … {np.max(best):g}] per component"
            if self.per_component
            else f"{best:g}",
            "grouped" if groups is not None else f"{self.cv_folds}-fold",
            error,
        )

    def extra_repr(self) -> str:
        return (
            f"in_features={self.in_features}, out_features={self.out_features}, "
            f"transform={self.transform}, residual={self.residual_net is not None}, "
            f"remeshed_rows={self.remeshed_rows}, per_component={self.per_component}"
        )
