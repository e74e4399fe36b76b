"""Style transfer through the spectrum (the paper's Eq. 8).

Given the eigenvalues of a *style* shape (no correspondence needed: any mesh, or just its
spectrum) and a *pose* shape in the model's representation, find the latent code

    v* = argmin_v  ‖W (Spec(X_style) − ρ(v))‖²  +  w ‖v − E(X_pose)‖²,

starting from ``v = E(X_pose)`` (``init="pose"``, the paper's choice) or from
``v = π(Spec(X_style))`` (``init="spectrum"``), and decode ``D(v*)``. Gradients flow
through ρ only (its weights frozen, batch norm in eval mode); the first term pulls the
intrinsic geometry towards the style's spectrum, the second keeps the code near the pose
shape's, so the extrinsic pose survives. ``w → ∞`` returns ``E(X_pose)``; ``w = 0`` is pure
spectrum matching in the latent space.

Choice: ``W``. Eq. 8 compares eigenvalues in the data's units (``weighting="none"``,
``W = I``), where λ30 dominates λ1 by two orders of magnitude and the scale of ``w``
depends on the dataset's length unit. The default ``weighting="std"`` divides each residual
by the training spectra's standard deviation of that eigenvalue (the buffer ρ's output is
scaled with), making the term dimensionless and ``w`` transferable between datasets.

The reported numbers are the paper's (its figures print the distance from the style
spectrum to the pose shape's and to the result's): with ``d(a, b) = Σ_i |a_i − b_i| / b_i``
(the Fig. 11 measure), ``d(Spec(X_pose), λ_style)``, ``d(ρ(v*), λ_style)`` and
``d(FEM(D(v*)), λ_style)``, the last recomputed on the decoded mesh.

Choice: the starting point. The objective is not convex (ρ is an MLP) and ρ is not injective
on every dataset: on faces, descending from ``E(X_pose)`` reaches a code whose ρ matches the
style spectrum but whose face is another identity (docs/applications.md § 2). ``init="spectrum"``
starts from the shape-from-spectrum code ``π(λ_style)`` instead, so the descent begins at the
style's identity and the proximity term pulls it towards the pose; the objective is the same
(with ``steps=0`` it returns ``D(π(λ_style))``; ``init="pose"`` then returns ``D(E(X_pose))``).

Choice: the spectrum in the loop. ``spectrum="rho"`` (the paper's) is ρ(v), fitted only
where training codes lie (the decoded mesh's own spectrum can stay far from the style's while
ρ(v*) matches it); ``"fem"`` uses the FEM eigenvalues of D(v) (:func:`fem_eigenvalues`,
degree ``fem_order``; one eigensolve per pair and step, needs ``faces``, not ρ).

Stopping rule (:func:`stop_reason`). Adam runs until the objective f of a pair stops
decreasing: after step t ≥ ``window`` it stops when the relative decrease over the last
``window`` steps, ``(f_{t−window} − f_t) / |f_{t−window}|``, is below ``tol``
(``"converged"``; ``"stalled"`` when f rose over the window), and at ``steps`` at the latest
(``"max_steps"``); ``tol=None`` always runs ``steps``. A batch of pairs is stopped pair by pair
(a stopped pair's code is held while the others go on), so a batch gives exactly what each
pair gives alone. The defaults (``conf/app/style_transfer.yaml``) were chosen on validation
triples with exact ground truth (docs/applications.md § 2).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch

from spec2shape.apps.shape_from_spectrum import check_spectrum
from spec2shape.errors import InputError
from spec2shape.spectral.autograd import fem_eigenvalues

log = logging.getLogger(__name__)

__all__ = ["StyleTransferResult", "stop_reason", "style_transfer"]

WEIGHTINGS = ("std", "none")
OPTIMIZERS = ("adam", "lbfgs")
INITS = ("pose", "spectrum")
SPECTRA = ("rho", "fem")


@dataclass
class StyleTransferResult:
    """Result of :func:`style_transfer`.

    Attributes
    ----------
    latent : (latent_dim,) float64, v*
    vertices : (n, d) float64, D(v*)
    rho : (k,) float64, ρ(v*)
    pose_latent : (latent_dim,) float64, E(X_pose)
    pose_rho : (k,) float64, ρ(E(X_pose))
    objective : float64 array, the objective (summed over pairs) before every step and at the end
    steps : int, optimiser steps taken
    final_objective : float, the objective of v*
    stop : str, why the optimiser stopped: "converged", "stalled" or "max_steps"
        (:func:`stop_reason`; L-BFGS: "converged" when it ended before ``steps``)

    With B pairs every field but ``objective`` has a leading axis of length B.
    """

    latent: np.ndarray
    vertices: np.ndarray
    rho: np.ndarray
    pose_latent: np.ndarray
    pose_rho: np.ndarray
    objective: np.ndarray
    steps: np.ndarray | int = 0
    final_objective: np.ndarray | float = np.nan
    stop: np.ndarray | str = "max_steps"


def _rho(model, codes: torch.Tensor) -> torch.Tensor:
    """ρ(codes), NaN for a model without ρ."""
    if model.rho is None:
        return torch.full((codes.shape[0], int(model.hparams.k)), float("nan"))
    return model.latent_to_spectrum(codes)


def stop_reason(history, tol: float | None, window: int) -> str | None:
    """Whether to stop after the last entry of ``history`` (the stopping rule above).

    Parameters
    ----------
    history : sequence of float
        The objective before step 0 and after each step taken, f_0..f_t.
    tol : float or None
        Relative decrease over ``window`` steps below which the optimiser stops; None: never.
    window : int, >= 1

    Returns
    -------
    "converged", "stalled" or None (go on).
    """
    t = len(history) - 1
    if tol is None or t < window:
        return None
    before, now = float(history[t - window]), float(history[t])
    decrease = (before - now) / max(abs(before), np.finfo(float).tiny)
    if decrease >= tol:
        return None
    return "stalled" if decrease < 0 else "converged"


def style_transfer(
    model,
    style_evals,
    pose_shape,
    w: float = 1.0,
    steps: int = 300,
    lr: float = 1e-2,
    weighting: str = "std",
    optimizer: str = "adam",
    tol: float | None = None,
    window: int = 20,
    init: str = "pose",
    spectrum: str = "rho",
    faces=None,
    fem_order: int = 2,
) -> StyleTransferResult:
    """Solve Eq. 8 for one (style spectrum, pose shape) pair.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode, with ρ)
    style_evals : (k,) or (B, k) float
        λ1..λk of the style shape (or of B style shapes, solved as B independent pairs).
    pose_shape : (n, d) or (B, n, d) float
        The pose shape(s) as E reads them (training connectivity, or a point cloud).
    w : float
        Weight of the latent proximity term, >= 0.
    steps : int
        Most optimiser steps (Adam) or L-BFGS iterations.
    lr : float
        Learning rate (Adam) or initial step (L-BFGS).
    weighting : {"std", "none"}
        Residual weighting ``W`` (module docstring).
    optimizer : {"adam", "lbfgs"}
    tol : float or None
        Stopping tolerance on the relative decrease of the objective (module docstring);
        L-BFGS uses it as its ``tolerance_change`` relative to the starting objective.
    window : int
        Steps over which the decrease is measured.
    init : {"pose", "spectrum"}
        Starting code: ``E(X_pose)`` or ``π(style_evals)`` (module docstring). The proximity
        term always pulls towards ``E(X_pose)``.
    spectrum : {"rho", "fem"}
        The spectrum of ``v`` in the loop: ρ(v) or the FEM eigenvalues of D(v) (module
        docstring).
    faces : (m, 3) int, optional
        The decoder's template triangles (needed by ``spectrum="fem"``).
    fem_order : {1, 2, 3}
        Lagrange degree of ``spectrum="fem"``.

    Returns
    -------
    StyleTransferResult
    """
    if spectrum not in SPECTRA:
        raise InputError(f"spectrum must be one of {SPECTRA}, got {spectrum!r}.")
    if spectrum == "rho" and model.rho is None:
        raise InputError(
            "style transfer needs ρ (latent → spectrum); this checkpoint was trained with "
            "model.use_rho=false (spectrum='fem' puts the FEM spectrum in its place)."
        )
    if spectrum == "fem" and faces is None:
        raise InputError(
            "spectrum='fem' needs the decoder's faces (a mesh model); point-cloud decoders "
            "have no mesh to compute the spectrum of."
        )
    if weighting not in WEIGHTINGS:
        raise InputError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}.")
    if optimizer not in OPTIMIZERS:
        raise InputError(f"optimizer must be one of {OPTIMIZERS}, got {optimizer!r}.")
    if init not in INITS:
        raise InputError(f"init must be one of {INITS}, got {init!r}.")
    if not (np.isfinite(w) and w >= 0) or steps < 0 or not lr > 0 or window < 1:
        raise InputError(
            f"need w >= 0, steps >= 0, lr > 0, window >= 1; got w={w}, steps={steps}, lr={lr}, "
            f"window={window}."
        )
    if tol is not None and not (np.isfinite(tol) and tol >= 0):
        raise InputError(f"tol must be None or a number >= 0, got {tol}.")
    single = np.ndim(style_evals) == 1
    lam = torch.as_tensor(check_spectrum(model, style_evals, "style spectrum"), dtype=torch.float32)
    poses = np.asarray(pose_shape, dtype=np.float32)
    poses = poses[None] if poses.ndim == 2 else poses
    if poses.shape[0] != lam.shape[0]:
        raise InputError(
            f"{lam.shape[0]} style spectra but {poses.shape[0]} pose shapes; give one of each "
            "per pair."
        )
    if optimizer == "lbfgs" and lam.shape[0] > 1:
        raise InputError("optimizer='lbfgs' solves one pair at a time (its line search is shared).")
    scale = model.spectrum_std.detach() if weighting == "std" else torch.ones_like(lam[0])
    params = list(model.parameters())
    flags = [p.requires_grad for p in params]
    for p in params:  # gradients through ρ only: no weight receives any
        p.requires_grad_(False)
    try:
        with torch.no_grad():
            z0 = model.encode(poses)
            pose_rho = _rho(model, z0)
            v0 = z0 if init == "pose" else model.spectrum_to_latent(lam)
        v = v0.clone().requires_grad_(True)

        k = lam.shape[1]

        held_evals: dict[int, torch.Tensor] = {}

        def spectrum_of(codes: torch.Tensor, active=None) -> torch.Tensor:
            if spectrum == "rho":
                return model.latent_to_spectrum(codes)
            rows = []
            for i, x in enumerate(model.decode(codes).double()):
                if active is not None and not active[i] and i in held_evals:
                    rows.append(held_evals[i])  # a stopped pair's code, hence λ, is held
                    continue
                evals = fem_eigenvalues(x, faces, k, order=fem_order, tol=1e-6)
                held_evals[i] = evals.detach()
                rows.append(evals)
            return torch.stack(rows).to(lam.dtype)

        def objective(active=None) -> torch.Tensor:
            # Per pair: rows are independent (batch norm in eval mode) and Adam's update is
            # elementwise, so a batch of pairs is solved exactly as each pair alone.
            residual = (lam - spectrum_of(v, active)) / scale
            return (residual**2).sum(1) + w * ((v - z0) ** 2).sum(1)

        n_pairs = lam.shape[0]
        taken = np.full(n_pairs, steps)
        reasons = np.full(n_pairs, "max_steps", dtype=object)
        if optimizer == "adam":
            rows = []  # (steps taken + 1, B) per-pair objective
            done = torch.zeros(n_pairs, dtype=torch.bool)
            opt = torch.optim.Adam([v], lr=lr)
            for t in range(steps + 1):
                loss = objective(~done)
                rows.append(loss.detach().double().numpy())
                for i in np.flatnonzero(~done.numpy()):
                    reason = stop_reason([r[i] for r in rows], tol, window)
                    if reason is not None:
                        done[i], taken[i], reasons[i] = True, t, reason
                if t == steps or bool(done.all()):
                    break
                held = v.detach().clone()
                opt.zero_grad()
                loss[~done].sum().backward()
                opt.step()
                with torch.no_grad():  # a stopped pair keeps its code
                    v[done] = held[done]
            history = [float(r.sum()) for r in rows]
            final = rows[-1]
        else:
            history = []
            if steps:
                with torch.no_grad():
                    start = float(objective().sum())
                opt = torch.optim.LBFGS(
                    [v],
                    lr=lr,
                    max_iter=steps,
                    line_search_fn="strong_wolfe",
                    **({} if tol is None else {"tolerance_change": tol * abs(start)}),
                )

                def closure():
                    opt.zero_grad()
                    loss = objective().sum()
                    loss.backward()
                    history.append(float(loss.detach()))
                    return loss

                opt.step(closure)
                taken[:] = opt.state[v].get("n_iter", steps)
                if taken[0] < steps:
                    reasons[:] = "converged"
            with torch.no_grad():
                final = objective().double().numpy()
            history.append(float(final.sum()))
        with torch.no_grad():
            latent = v.detach()
            rho = _rho(model, latent)
            vertices = model.decode(latent)
    finally:
        for p, flag in zip(params, flags, strict=True):
            p.requires_grad_(flag)
    log.info(
        "style transfer: objective %.4g -> %.4g, steps %s, stop %s",
        history[0],
        history[-1],
        taken.tolist(),
        sorted(set(reasons.tolist())),
    )

    def out(t: torch.Tensor) -> np.ndarray:
        a = t.double().numpy()
        return a[0] if single else a

    return StyleTransferResult(
        latent=out(latent),
        vertices=out(vertices),
        rho=out(rho),
        pose_latent=out(z0),
        pose_rho=out(pose_rho),
        objective=np.asarray(history),
        steps=int(taken[0]) if single else taken,
        final_objective=float(final[0]) if single else final,
        stop=str(reasons[0]) if single else reasons.astype(str),
    )
