"""Planar isospectralization: hear the shape of a drum (Cosmo et al. 2019, planar case).

Deform a planar triangulation ``X ∈ R^{n×2}`` (boundary vertices ``B``, interior ``I``) in the
plane until the first Laplacian eigenvalues of the domain match targets ``μ_1..μ_k``. As in
the authors' planar code (lcosmo/isospectralization, ``code_for_2D``), boundary and interior
vertices minimise different energies — the boundary carries the shape, the interior only the
discretisation:

    E_B = w_λ · ½ Σ_{i≤k} (λ_i(X)/μ_i − 1)² / k        spectral misfit (relative)
        + w_∂ d(t) · Σ_{e ∈ ∂} ‖e‖ / P₀                  boundary length (decayed)
        + E_flip
    E_I = w_in · (½ Σ_e ‖e‖² / ē₀² + ½ Var(A_T / Ā₀))   edge-length and area-uniformity
        + E_flip                                          penalties of the interior
    E_flip = w_flip · ½ Σ_T min(s 2A_T / (2Ā₀) − ε, 0)²   flip barrier

with ``A_T`` the signed triangle areas, ``s`` the sign of the start mesh's orientation,
``d(t)`` the cosine decay of :func:`~spec2shape.baselines.isospectral_common.cosine_decay`,
and ``P₀, ē₀, Ā₀`` the start's perimeter, mean edge length and mean triangle area (so every
weight is dimensionless). Each vertex follows the gradient of its own energy (boundary: E_B,
interior: E_I) every step — the published code alternates the two every 10 steps; a
combined step needs one eigensolve instead of two and converges in fewer steps.
Optimiser: Adam with a cosine learning-rate decay to ``lr_final`` (the constant rate of the
published code leaves Adam's steady-state jitter, ~lr, in the eigenvalues).

Choices, where the published recipe differs or is silent:

* **Eigenvalues.** Any boundary condition (``"dirichlet"``: the drum; ``"neumann"``: the
  published code's matrices, λ0 = 0 excluded) and Lagrange degree by
  :func:`spec2shape.spectral.autograd.fem_eigenvalues`; default P2, whose discretisation
  error on a few hundred vertices (~6e-4 relative) is below the target accuracy, where P1
  (the published cotangent Laplacian) is off by ~4e-2 — more than the shape signal.
* **Misfit.** Relative, ``λ_i/μ_i − 1`` (the published ``(λ_i − μ_i)/i`` weights the upper
  eigenvalues by their size): it is unit-free, and the reported error is its mean modulus.
* **Units.** The optimisation runs with the start shape scaled to unit area.
* **No remeshing.** The published code re-triangulates every 500 steps; here the
  connectivity is kept (the result is in vertex correspondence with the start), and the
  interior penalties plus the flip barrier keep the triangles valid. A flip left at the end
  is reported (``flipped``), never hidden.
* **What it cannot do.** Topology: holes are not created or closed; the target spectrum
  fixes the shape only up to rigid motions, reflections and (rare) isospectral partners,
  and the optimisation is local: it lands on the branch reachable from the start.

:func:`isospectralize_planar` returns the same :class:`~spec2shape.baselines.
isospectral_common.IsospectralizationResult` as the 3D method.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import threadpoolctl
import torch

from spec2shape.baselines.isospectral_common import (
    EIGENSOLVE_ERRORS,
    IsospectralizationResult,
    cosine_decay,
    mean_relative_error,
)
from spec2shape.errors import ConfigError, InputError
from spec2shape.geometry.checks import check_manifold, connected_components, validate_mesh
from spec2shape.spectral.autograd import fem_eigenvalues
from spec2shape.spectral.boundary import boundary_dofs, check_boundary

__all__ = ["PlanarIsospectralizationConfig", "isospectralize_planar", "signed_areas"]

log = logging.getLogger(__name__)

PLANAR_TERMS = ("spectral", "boundary_length", "inner", "flip")


@dataclass(frozen=True)
class PlanarIsospectralizationConfig:
    """Settings of :func:`isospectralize_planar` (module docstring for the energies).

    Attributes
    ----------
    k : int
        Number of matched eigenvalues.
    boundary : {"dirichlet", "neumann"}
        Boundary condition of the spectra (of the target and the optimised shape).
    steps : int
        Adam steps.
    lr, lr_final : float
        Initial and final Adam learning rate (cosine decay), in units of the start shape
        scaled to unit area.
    spectral_reg, boundary_reg, inner_reg, flip_reg : float
        ``w_λ, w_∂, w_in, w_flip``.
    flip_margin : float
        ``ε``: triangles whose oriented area falls below ``ε`` times the start's mean area
        are penalised.
    decay_target : float
        Final fraction of the decayed boundary-length weight.
    order : {1, 2, 3}
        Lagrange degree of the eigenvalues.
    eig_tol : float
        Eigensolver residual tolerance.
    min_rel_error : float or None
        Stop once the mean relative eigenvalue error is below it (None: run all steps).
    seed : int
        Seed of the restart jitter.
    blas_threads : int or None
        BLAS threads during the optimisation (None: leave as is). The pencils of a few
        hundred vertices are solved densely, and a 430-DOF ``eigh`` takes 54 ms on one
        thread but 1.0 s on two on a loaded 2-core machine, so the default is 1.
    """

    k: int = 20
    boundary: str = "dirichlet"
    steps: int = 1000
    lr: float = 2e-3
    lr_final: float = 2e-5
    spectral_reg: float = 1.0
    boundary_reg: float = 1e-3
    inner_reg: float = 1e-2
    flip_reg: float = 1e4
    flip_margin: float = 0.1
    decay_target: float = 0.05
    order: int = 2
    eig_tol: float = 1e-8
    min_rel_error: float | None = 1e-4
    seed: int = 0
    blas_threads: int | None = 1

    def __post_init__(self):
        check_boundary(self.boundary, "PlanarIsospectralizationConfig")
        if self.k < 1 or self.steps < 1:
            raise ConfigError(f"k and steps must be >= 1, got k={self.k}, steps={self.steps}.")
        if not (self.lr > 0 and 0 < self.lr_final <= self.lr):
            raise ConfigError(
                f"need lr > 0 and 0 < lr_final <= lr, got lr={self.lr}, lr_final={self.lr_final}."
            )
        if self.order not in (1, 2, 3):
            raise ConfigError(f"order must be 1, 2 or 3, got {self.order!r}.")


def signed_areas(x, faces) -> torch.Tensor | np.ndarray:
    """Signed triangle areas of a planar mesh (positive for counter-clockwise faces).

    Parameters
    ----------
    x : torch.Tensor or ndarray, float, shape (n, 2)
    faces : ndarray or torch.Tensor, int, shape (m, 3)

    Returns
    -------
    torch.Tensor or ndarray, shape (m,)
        Same type as ``x``; units of ``x`` squared.
    """
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    u, w = b - a, c - a
    return 0.5 * (u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])


class _PlanarEnergies:
    """Connectivity data and the dimensionless energies of the module docstring."""

    def __init__(self, x0: torch.Tensor, faces: np.ndarray, cfg: PlanarIsospectralizationConfig):
        n = x0.shape[0]
        self.cfg = cfg
        self.faces_np = faces
        self.faces = torch.as_tensor(faces, dtype=torch.long)
        e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
        edges, counts = np.unique(e, axis=0, return_counts=True)
        self.edges = torch.as_tensor(edges, dtype=torch.long)
        self.boundary_edges = torch.as_tensor(edges[counts == 1], dtype=torch.long)
        on_b = np.zeros(n, dtype=bool)
        on_b[boundary_dofs(faces, n, 1)] = True
        self.on_boundary = torch.as_tensor(on_b)[:, None]
        area0 = signed_areas(x0, self.faces)
        self.orientation = float(torch.sign(area0.sum()))
        self.mean_area = float(area0.abs().mean())
        self.mean_edge = float(self._lengths(x0, self.edges).mean())
        self.perimeter = float(self._lengths(x0, self.boundary_edges).sum())

    @staticmethod
    def _lengths(x, edges):
        return (x[edges[:, 0]] - x[edges[:, 1]]).norm(dim=1)

    def flipped(self, x: torch.Tensor) -> int:
        """Number of triangles whose orientation differs from the start mesh's."""
        return int((self.orientation * signed_areas(x, self.faces) <= 0).sum())

    def terms(self, x, target, decay):
        """Energy terms (dict of scalar tensors) and the eigenvalues λ(x) (detached)."""
        cfg = self.cfg
        # Boundary vertices see E_B, interior vertices E_I (module docstring): each energy is
        # evaluated on a copy of x in which the other set is constant.
        x_b = torch.where(self.on_boundary, x, x.detach())
        x_i = torch.where(self.on_boundary, x.detach(), x)
        lam = fem_eigenvalues(
            x_b,
            self.faces_np,
            cfg.k,
            order=cfg.order,
            tol=cfg.eig_tol,
            boundary=cfg.boundary,
        )
        rel_area = self.orientation * signed_areas(x, self.faces) / self.mean_area
        area_i = signed_areas(x_i, self.faces) / self.mean_area
        terms = {
            "spectral": cfg.spectral_reg * 0.5 * ((lam / target - 1) ** 2).sum() / cfg.k,
            "boundary_length": cfg.boundary_reg
            * decay
            * self._lengths(x_b, self.boundary_edges).sum()
            / self.perimeter,
            "inner": cfg.inner_reg
            * (
                0.5 * (self._lengths(x_i, self.edges) / self.mean_edge).pow(2).sum()
                + 0.5 * area_i.var(unbiased=False)
            ),
            "flip": cfg.flip_reg
            * 0.5
            * torch.clamp(rel_area - cfg.flip_margin, max=0).pow(2).sum(),
        }
        return terms, lam.detach()


def _check_planar_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v, f = validate_mesh(vertices, faces, source="isospectralize_planar")
    if v.shape[1] != 2:
        raise InputError(
            f"isospectralize_planar: vertices must be (n, 2) planar coordinates, got shape "
            f"{v.shape}; surfaces in R³ are optimised by isospectralize."
        )
    check_manifold(f, source="isospectralize_planar")
    n_comp, _ = connected_components(f, v.shape[0])
    if n_comp != 1:
        raise InputError(
            f"isospectralize_planar: the mesh has {n_comp} connected components; pass one "
            "connected planar domain."
        )
    if boundary_dofs(f, v.shape[0], 1).size == 0:
        raise InputError(
            "isospectralize_planar: the mesh has no boundary edges; it is not a planar domain."
        )
    area = signed_areas(v, f)
    if not (np.all(area > 0) or np.all(area < 0)):
        raise InputError(
            f"isospectralize_planar: the start mesh folds over itself: {int((area > 0).sum())} "
            f"faces are counter-clockwise and {int((area < 0).sum())} clockwise; pass a valid "
            "(non-overlapping, consistently oriented) triangulation, e.g. from "
            "spectral.planar.triangulate_polygon."
        )
    return v, f


def isospectralize_planar(
    vertices,
    faces,
    target_evals,
    config: PlanarIsospectralizationConfig | None = None,
    callback: Callable[[int, dict], None] | None = None,
) -> IsospectralizationResult:
    """Deform a planar mesh in the plane until its spectrum matches ``target_evals``.

    Parameters
    ----------
    vertices : array_like, float, shape (n, 2)
        Start shape (any length unit L): a connected, consistently oriented triangulation of
        a planar domain (e.g. :func:`spec2shape.spectral.planar.triangulate_polygon`).
    faces : array_like, int, shape (m, 3)
    target_evals : array_like, float, shape (K,)
        Target λ1..λK in 1/L², ``K ≥ config.k``, of ``config.boundary`` type (Neumann: the
        constant mode excluded).
    config : PlanarIsospectralizationConfig, optional
    callback : callable, optional
        ``callback(step, row)`` after every step with that step's history row (a progress
        bar, a log).

    Returns
    -------
    IsospectralizationResult
        ``vertices`` (n, 2) in L: the flip-free step with the lowest ``rel_error`` (the
        last step if none was flip-free; ``flipped`` then says how many triangles are);
        ``history`` rows with ``step``, ``total``, the terms of :data:`PLANAR_TERMS`,
        ``rel_error`` (mean |λ_i/μ_i − 1|) and ``flipped``; ``evals`` λ1..λk of
        ``vertices`` in 1/L².

    Raises
    ------
    ValueError
        Vertices not (n, 2), several components, no boundary, a folded start mesh, too few
        target values, non-positive targets.
    """
    cfg = config or PlanarIsospectralizationConfig()
    v, f = _check_planar_mesh(vertices, faces)
    mu = np.asarray(target_evals, dtype=np.float64).ravel()
    if mu.size < cfg.k or not np.all(np.isfinite(mu[: cfg.k])) or np.any(mu[: cfg.k] <= 0):
        raise InputError(
            f"isospectralize_planar: target_evals needs {cfg.k} finite positive values "
            f"(config.k), got {mu.size} values (min {mu.min() if mu.size else None}); pass "
            f"more eigenvalues or lower k (a Neumann target excludes the constant mode 0)."
        )
    scale = 1.0 / math.sqrt(abs(float(signed_areas(v, f).sum())))
    target = torch.as_tensor(mu[: cfg.k] / scale**2)
    x0 = torch.as_tensor(v * scale)
    energies = _PlanarEnergies(x0, f, cfg)
    rng = np.random.default_rng(cfg.seed)
    best = (math.inf, x0.clone(), None)
    start = time.perf_counter()
    with threadpoolctl.threadpool_limits(cfg.blas_threads):
        x0, dx, history, restarts, best = _optimise(x0, target, energies, cfg, rng, best, callback)
    if best[2] is None:
        # No flip-free step at all: report the last shape and its flips honestly.
        best = (history[-1]["rel_error"] if history else math.inf, (x0 + dx).detach(), None)
    x_out = best[1]
    return IsospectralizationResult(
        vertices=x_out.numpy() / scale,
        history=history,
        seconds=time.perf_counter() - start,
        restarts=restarts,
        config=asdict(cfg),
        evals=None if best[2] is None else best[2] * scale**2,
        rel_error=best[0],
        flipped=energies.flipped(x_out),
    )


def _optimise(x0, target, energies, cfg, rng, best, callback):
    """The Adam loop of :func:`isospectralize_planar` (unit-area coordinates)."""
    dx = torch.zeros_like(x0, requires_grad=True)
    opt = torch.optim.Adam([dx], lr=cfg.lr)
    history: list[dict] = []
    restarts = 0
    for step in range(cfg.steps):
        c = 0.5 * (1 + math.cos(math.pi * step / cfg.steps))
        for group in opt.param_groups:
            group["lr"] = cfg.lr_final + (cfg.lr - cfg.lr_final) * c
        decay = cosine_decay(step + 1, cfg.steps, cfg.decay_target)
        x = x0 + dx
        try:
            terms, lam = energies.terms(x, target, decay)
        except EIGENSOLVE_ERRORS as err:
            # The shape itself is invalid for the eigensolver (e.g. a collapsed triangle):
            # restart from the last valid shape, jittered, as the published code does.
            log.warning("isospectralize_planar: step %d: eigensolve failed (%s)", step, err)
            restarts += 1
            x0 = best[1] + torch.as_tensor(rng.random(x0.shape) - 0.5) * 1e-4
            dx = torch.zeros_like(x0, requires_grad=True)
            opt = torch.optim.Adam([dx], lr=cfg.lr)
            continue
        total = sum(terms.values())
        rel = mean_relative_error(lam.numpy(), target.numpy())
        flipped = energies.flipped(x.detach())
        row = {"step": step, "total": total.item(), "rel_error": rel, "flipped": flipped}
        row.update({name: t.item() for name, t in terms.items()})
        history.append(row)
        if callback is not None:
            callback(step, row)
        if flipped == 0 and rel < best[0]:
            best = (rel, x.detach().clone(), lam.numpy())
        if cfg.min_rel_error is not None and rel < cfg.min_rel_error and flipped == 0:
            break
        opt.zero_grad()
        total.backward()
        opt.step()
    return x0, dx, history, restarts, best
