"""Test-time latent refinement: make the decoded shape's own spectrum match the target.

``D(π(μ))`` is one forward pass; its spectrum ``λ(D(π(μ)))`` need not equal ``μ``. Through
the differentiable FEM eigenvalues (:func:`spec2shape.spectral.autograd.fem_eigenvalues`)
the code is refined so that it does, staying on the decoder's manifold:

    v* = argmin_v  (1/k) Σ_i ((λ_i(D(v)) − μ_i) / μ_i)²,     v₀ = π(μ),

by Adam on ``v`` (the weights fixed). The relative misfit weighs all ``k`` eigenvalues alike
and does not depend on the length unit (a plain ``‖λ − μ‖²`` is dominated by the largest,
least accurate eigenvalues). The best code seen is returned.

Where the manifold cannot reach ``μ``, :func:`correct_vertices` leaves it with a smooth
displacement of the refined mesh:

    dX* = argmin_dX  (1/k) Σ_i ((λ_i(X₀ + dX) − μ_i) / μ_i)²  +  w · mean_v ‖(B dX)_v‖² / ℓ²,

``B = D⁻¹A − I`` the umbrella operator, ``ℓ`` the bounding-box diagonal of ``X₀`` (penalty
and Adam's step ``lr · ℓ`` unit-free), ``dX₀ = 0``. Adam on ``dX`` itself moves every vertex
by about ``lr`` in the sign of its own gradient, which folds small triangles within a step;
with ``diffusion = τ > 0`` it works on ``U``, ``dX = (I + τL)⁻¹ U`` (``L = D − A`` the mesh
graph's Laplacian; the "large steps" parametrisation of Nicolet et al. 2021): a gradient in
``U`` is the vertex gradient diffused over about √τ rings. ``I + τL`` is sparse SPD and
fixed, factorised once; the backward pass is the same solve.

The FEM spectrum cannot see a folded triangle (its area element is √det g ≥ 0), so nothing
in the misfit stops the mesh from crumpling while the eigenvalues match. Two guards: a
barrier ``f · mean_t max(0, ½ − cos θ_t)²`` on the angle θ_t between each triangle's normal
and its normal in ``X₀`` (free up to 60°), and the returned step is the best among the steps
with no triangle turned by more than 90° (``X₀`` when none is).

Both take ``callback(step, misfit)``, called after every misfit evaluation (step 0 = the
start); ``False`` stops the loop (a user's cancel) and the best step so far is returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from spec2shape.baselines.isospectralization import MeshOperators
from spec2shape.errors import InputError
from spec2shape.spectral.autograd import fem_eigenvalues

__all__ = [
    "LatentRefinement",
    "VertexCorrection",
    "correct_vertices",
    "refine_latent",
    "relative_misfit",
]

# callback(step, misfit) -> False to stop (module docstring).
StepCallback = Callable[[int, float], "bool | None"]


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


@dataclass
class VertexCorrection:
    """Output of :func:`correct_vertices`.

    Attributes
    ----------
    vertices : ndarray, shape (n, 3)
        ``X₀ + dX`` at the best step.
    misfits : list of float
        Relative misfit at every step (step 0 = ``X₀``).
    seconds : float
    """

    vertices: np.ndarray
    misfits: list[float] = field(default_factory=list)
    seconds: float = 0.0


def _positive_target(target_evals, name: str) -> torch.Tensor:
    mu = torch.as_tensor(np.asarray(target_evals, dtype=np.float64).ravel())
    if not torch.all(mu > 0):
        raise InputError(f"{name}: target_evals must be positive (λ_1..λ_k, no zero mode).")
    return mu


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
    callback: StepCallback | None = None,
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
    callback : callable, optional
        ``callback(step, misfit)``; ``False`` stops the loop (module docstring).

    Returns
    -------
    LatentRefinement
    """
    mu = _positive_target(target_evals, "refine_latent")
    start = time.perf_counter()
    with torch.no_grad():
        if init is None:
            z0 = model.spectrum_to_latent(mu[None].to(model.dtype))[0]
        else:
            z0 = torch.as_tensor(np.asarray(init), dtype=model.dtype)
    z = z0.detach().clone().requires_grad_(True)

    def misfit(z):
        x = model.decode(z[None])[0].double()
        return relative_misfit(fem_eigenvalues(x, faces, mu.numel(), order=order, mass=mass,
                                               tol=eig_tol), mu)  # fmt: skip

    best, misfits = _minimise(z, misfit, steps=steps, lr=lr, callback=callback)
    with torch.no_grad():
        verts = model.decode(best[None])[0].double().numpy()
    return LatentRefinement(
        latent=best.numpy().astype(np.float64),
        vertices=verts,
        misfits=misfits,
        seconds=time.perf_counter() - start,
    )


def correct_vertices(
    vertices,
    faces,
    target_evals,
    *,
    steps: int = 60,
    lr: float = 2e-3,
    smoothness: float = 1e2,
    flip_barrier: float = 1.0,
    diffusion: float = 0.0,
    order: int = 1,
    mass: str = "lumped",
    eig_tol: float = 1e-6,
    callback: StepCallback | None = None,
) -> VertexCorrection:
    """A smooth vertex displacement that lowers the relative misfit (module docstring).

    Parameters
    ----------
    vertices : array_like, float, shape (n, 3)
        ``X₀``, e.g. the decode of :func:`refine_latent`'s code.
    faces : array_like, int, shape (m, 3)
    target_evals : array_like, float, shape (k,)
        ``μ_1..μ_k`` > 0 in 1 / (the vertices' unit)².
    steps : int
        Adam steps (0: ``X₀`` and its misfit).
    lr : float
        Adam learning rate as a fraction of the bounding-box diagonal.
    smoothness : float
        ``w``, the weight of the umbrella penalty.
    flip_barrier : float
        ``f``, the weight of the normal-turning barrier (module docstring; 0: none — the
        result still has no flipped triangle, but fewer steps may qualify).
    diffusion : float
        ``τ`` of the smooth parametrisation ``dX = (I + τL)⁻¹ U`` (module docstring; 0: Adam
        on ``dX`` itself).
    order, mass, eig_tol
        Discretisation of ``λ`` and eigensolver tolerance (see :func:`fem_eigenvalues`).
    callback : callable, optional
        ``callback(step, misfit)``; ``False`` stops the loop (module docstring).

    Returns
    -------
    VertexCorrection
    """
    mu = _positive_target(target_evals, "correct_vertices")
    start = time.perf_counter()
    x0 = torch.as_tensor(np.asarray(vertices, dtype=np.float64))
    f = np.asarray(faces, dtype=np.int64)
    ops = MeshOperators(f, x0.shape[0])
    diag = float((x0.max(0).values - x0.min(0).values).norm())
    u = torch.zeros_like(x0, requires_grad=True)
    to_dx = _diffusion(ops, diffusion) if diffusion > 0 else (lambda u: u)

    def misfit(u):
        lam = fem_eigenvalues(x0 + to_dx(u), f, mu.numel(), order=order, mass=mass, tol=eig_tol)
        return relative_misfit(lam, mu)

    n0 = _unit_normals(x0, f)

    def turning(dx):  # cos of each triangle's normal against its normal in X₀
        return (_unit_normals(x0 + dx, f) * n0).sum(1)

    def penalty(u):
        dx = to_dx(u)
        smooth = smoothness * ops.umbrella(dx).pow(2).sum(1).mean() / diag**2
        wall = torch.clamp(_FREE_TURN - turning(dx), min=0.0).pow(2).mean()
        return smooth + flip_barrier * wall

    best, misfits = _minimise(
        u, misfit, steps=steps, lr=lr * diag, penalty=penalty, callback=callback,
        feasible=lambda u: bool((turning(to_dx(u)) >= 0).all()),
    )  # fmt: skip
    with torch.no_grad():
        vertices = (x0 + to_dx(best)).numpy()
    return VertexCorrection(vertices=vertices, misfits=misfits, seconds=time.perf_counter() - start)


def _diffusion(ops: MeshOperators, tau: float):
    """``U ↦ (I + τL)⁻¹ U`` as a differentiable map (symmetric: the backward is the same
    solve), ``L = D − A`` of the mesh graph (``ops``' edges and degrees), factorised once."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import factorized

    e = ops.edges.numpy()
    n = ops.degree.shape[0]
    a = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    lap = sp.diags(ops.degree.numpy().ravel()) - (a + a.T)
    solve = factorized((sp.identity(n) + tau * lap).tocsc())

    def apply(x: torch.Tensor) -> torch.Tensor:
        cols = [solve(c) for c in x.detach().numpy().T]
        return torch.as_tensor(np.stack(cols, axis=1), dtype=x.dtype)

    class _Solve(torch.autograd.Function):
        @staticmethod
        def forward(ctx, x):
            return apply(x)

        @staticmethod
        def backward(ctx, grad):
            return apply(grad)

    return _Solve.apply


# Normals may turn freely up to 60° (cos = 0.5) before the barrier acts.
_FREE_TURN = 0.5


def _unit_normals(x: torch.Tensor, faces: np.ndarray) -> torch.Tensor:
    t = x[torch.as_tensor(faces)]
    n = torch.linalg.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0], dim=1)
    return n / n.norm(dim=1, keepdim=True).clamp_min(1e-300)


def _minimise(param, misfit, *, steps: int, lr: float, penalty=None, callback=None, feasible=None):
    """Adam on ``param`` for ``steps`` steps on ``misfit(param)`` (+ ``penalty(param)``);
    ``(best param, misfit at every step)``, step 0 = the start (always a candidate), the best
    by the misfit alone among the steps where ``feasible(param)`` holds (all without it);
    ``callback(step, misfit) is False`` stops after that step's evaluation."""
    opt = torch.optim.Adam([param], lr=lr)
    best = (float("inf"), param.detach().clone())
    misfits = []
    for step in range(steps + 1):
        value = misfit(param)
        misfits.append(value.item())
        if misfits[-1] < best[0] and (step == 0 or feasible is None or feasible(param.detach())):
            best = (misfits[-1], param.detach().clone())
        cancelled = callback is not None and callback(step, misfits[-1]) is False
        if step == steps or cancelled:
            break
        loss = value if penalty is None else value + penalty(param)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return best[1], misfits
