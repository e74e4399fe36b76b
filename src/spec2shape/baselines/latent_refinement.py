"""Test-time latent refinement: make the decoded shape's own spectrum match the target.

The network's prediction ``D(π(μ))`` is one forward pass; its spectrum ``λ(D(π(μ)))`` need
not equal ``μ``. With the differentiable FEM eigenvalues
(:func:`spec2shape.spectral.autograd.fem_eigenvalues`) the latent code can be refined so
that it does, staying on the decoder's shape manifold:

    v* = argmin_v  (1/k) Σ_i ((λ_i(D(v)) − μ_i) / μ_i)²,     v₀ = π(μ),

by Adam on ``v`` (gradient through the eigenvalue layer and the decoder; the network's
weights are fixed). The relative misfit (rather than the plain ``‖λ − μ‖²``) weighs all
``k`` eigenvalues alike and does not depend on the length unit — the plain squared misfit is
dominated by the largest eigenvalues, which are also the least accurate (discretisation
and decimation errors grow with ``i``). The returned code is the best one seen (lowest
misfit), so the refinement never ends worse than ``π(μ)`` by its own criterion.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from spec2shape.errors import InputError
from spec2shape.spectral.autograd import fem_eigenvalues

__all__ = ["LatentRefinement", "refine_latent", "relative_misfit"]


def relative_misfit(evals: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``(1/k) Σ ((λ_i − μ_i) / μ_i)²`` (dimensionless)."""
    return (((evals - target) / target) ** 2).mean()


@dataclass
class LatentRefinement:
    """Output of :func:`refine_latent`.

    Attributes
    ----------
    latent : ndarray, shape (latent_dim,)
        Best code found.
    vertices : ndarray, shape (n, 3)
        ``D(latent)``.
    misfits : list of float
        Relative misfit at every step (step 0 = the initial code).
    seconds : float
    """

    latent: np.ndarray
    vertices: np.ndarray
    misfits: list[float] = field(default_factory=list)
    seconds: float = 0.0


def refine_latent(
    model,
    target_evals,
    faces,
    *,
    init=None,
    steps: int = 50,
    lr: float = 1e-2,
    order: int = 1,
    mass: str = "lumped",
    eig_tol: float = 1e-6,
) -> LatentRefinement:
    """Refine the latent code so that ``λ(D(v))`` matches ``target_evals`` (module docstring).

    Parameters
    ----------
    model : SpectralAutoencoder
        Trained mesh model (decoder output in correspondence with ``faces``); eval mode.
    target_evals : array_like, float, shape (k,)
        ``μ_1..μ_k`` > 0 in the dataset's units; ``k`` may differ from the model's.
    faces : array_like, int, shape (m, 3)
        The decoder's template triangles.
    init : array_like, shape (latent_dim,), optional
        Starting code; default ``π(μ)`` (needs ``k`` = the model's k).
    steps : int
        Adam steps.
    lr : float
        Adam learning rate in latent units (the codes are tanh outputs in [−1, 1]).
    order, mass, eig_tol
        Discretisation of ``λ`` and eigensolver tolerance (see :func:`fem_eigenvalues`).

    Returns
    -------
    LatentRefinement
    """
    mu = torch.as_tensor(np.asarray(target_evals, dtype=np.float64).ravel())
    if not torch.all(mu > 0):
        raise InputError("refine_latent: target_evals must be positive (λ_1..λ_k, no zero mode).")
    start = time.perf_counter()
    with torch.no_grad():
        if init is None:
            z0 = model.spectrum_to_latent(mu[None].to(model.dtype))[0]
        else:
            z0 = torch.as_tensor(np.asarray(init), dtype=model.dtype)
    z = z0.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=lr)
    k = mu.numel()
    best = (float("inf"), z0.detach().clone())
    misfits = []
    for step in range(steps + 1):
        x = model.decode(z[None])[0].double()
        lam = fem_eigenvalues(x, faces, k, order=order, mass=mass, tol=eig_tol)
        loss = relative_misfit(lam, mu)
        misfits.append(loss.item())
        if misfits[-1] < best[0]:
            best = (misfits[-1], z.detach().clone())
        if step == steps:
            break
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        verts = model.decode(best[1][None])[0].double().numpy()
    return LatentRefinement(
        latent=best[1].numpy().astype(np.float64),
        vertices=verts,
        misfits=misfits,
        seconds=time.perf_counter() - start,
    )
