"""Isospectralization (Cosmo, Panine, Rampini, Ovsjanikov, Bronstein, Rodolà, CVPR 2019).

Deform a mesh ``X = X₀ + dX`` until its Laplace–Beltrami eigenvalues match target values
``μ_1..μ_n``, by Adam on the displacement ``dX``, minimising (at step ``t`` of a stage)

    E(dX) = 1e2 · ½ Σ_{i≤n} ((λ_i(X) − μ_i) / i)² / n                       spectral misfit
          + w_c d(t) · ½ ‖B dX‖²          B = D⁻¹A − I, the uniform ("barycentric") graph
                                           Laplacian: dX minus the mean of its neighbours
          + w_s d(t) · ½ ‖L(X) dX‖²       L(X): the cotangent stiffness of the current X
          − w_v d(t) · V(X)               V: enclosed volume Σ_T c_T · n_T A_T / 3
          + w_2 · ½ ‖a(X) ⊙ dX‖²          a(X): barycentric vertex areas (no decay)

with the cosine decay ``d(t) = (1 − d_min) · ½ (1 + cos(π min(t, S/2) / (S/2))) + d_min``
(``S`` steps per stage: the regularisers fall to ``d_min`` = 1 % in the first half of each
stage and stay there). These are the settings of the authors' public code
(lcosmo/isospectralization, ``code_for_3D``, ``smoothing="displacement"``):
``w_c = w_s = 2e3``, ``w_v = 1e1``, ``w_2 = 2e6``, Adam lr 2.5e-4, every gradient entry
clipped to ±1e-4, stages matching 10 → 20 → 30 eigenvalues, 2,000 steps each, a fresh Adam
and ``dX = 0`` at the start of each stage (the next stage starts from the last shape), an
early stop of the stage once the spectral term is below 0.05 (checked every 100 steps),
and, when the eigensolve fails or the loss is not finite, a restart from the last valid shape
jittered by U(−½, ½) · 1e-3.

Choices where that code leaves room (documented, tested):

* **Eigenvalues.** The authors use a dense P1 cotangent Laplacian with the barycentric
  lumped mass and a dense eigendecomposition (hence "out of memory" at full resolution).
  Here the same discretisation by default (``order=1, mass="lumped"``) on the sparse,
  differentiable :func:`spec2shape.spectral.autograd.fem_eigenvalues`; ``order=3`` matches
  the cubic FEM of the target spectra instead.
* **Which eigenvalues.** Their spectrum includes ``λ₀ = 0`` as the first of the ``n``
  matched values (weight 1); ours excludes it: ``λ_1..λ_n`` with weights ``1/i``, the
  convention of the data's spectra.
* **Units.** The weights are tuned to shapes of unit size in metres (COMA, as run by Marin
  et al. 2020); the loss terms scale differently with length, so the optimisation runs in
  metres: ``length_unit_m`` converts the input coordinates (ICT-FaceKit: 0.01, cm).
* **Volume term.** ``−w_v V`` rewards volume (inflates: the outward branch, see
  ``docs/baselines/isospectralization.md``); ``V`` is oriented so that ``V(X₀) > 0`` (their
  signed ``V`` deflates on inward-oriented faces) and is off on open meshes, where it
  depends on the origin. Only eigensolver failures (:data:`EIGENSOLVE_ERRORS`, raised by
  the eigenvalue call alone) restart; ``(n, 2)`` input goes to the planar method.
* **B** uses the symmetric vertex adjacency (their matrix is built from directed face
  edges, so boundary edges count for one endpoint only); ``L(X)`` is differentiated through
  (it is recomputed from the current shape, as in their graph).

"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from spec2shape.baselines.isospectral_common import (
    EIGENSOLVE_ERRORS,
    IsospectralizationResult,
    cosine_decay,
    mean_relative_error,
)
from spec2shape.errors import InputError
from spec2shape.geometry.checks import validate_mesh
from spec2shape.spectral.autograd import MASS_TYPES, fem_eigenvalues
from spec2shape.spectral.boundary import boundary_dofs

__all__ = [
    "EIGENSOLVE_ERRORS",
    "IsospectralizationConfig",
    "IsospectralizationResult",
    "MeshOperators",
    "cosine_decay",
    "isospectral_terms",
    "isospectralize",
    "mean_relative_error",
]

log = logging.getLogger(__name__)

TERMS = ("spectral", "curvature", "smoothness", "volume", "l2")


@dataclass(frozen=True)
class IsospectralizationConfig:
    """Settings of :func:`isospectralize` (defaults: the authors' public code).

    Attributes
    ----------
    evals : tuple of int
        Number of matched eigenvalues per stage.
    steps : int
        Adam steps per stage (``S``).
    lr, clip : float
        Adam learning rate (metres per step, roughly) and the element-wise gradient clip.
    curvature_reg, smoothness_reg, volume_reg, l2_reg : float
        ``w_c, w_s, w_v, w_2`` of the module docstring.
    decay_target : float
        ``d_min``, the final fraction of the decayed weights.
    min_eval_loss : float or None
        Early stop of a stage when the spectral term falls below it (None: never).
    checkpoint : int
        Steps between early-stop checks.
    order, mass
        Discretisation of the eigenvalues (see :func:`fem_eigenvalues`).
    eig_tol : float
        Eigensolver residual tolerance (eigenvalue errors ~ its square, ~1e-12 relative).
    length_unit_m : float
        Metres per input length unit; the optimisation runs in metres.
    seed : int
        Seed of the restart jitter.
    """

    evals: tuple[int, ...] = (10, 20, 30)
    steps: int = 2000
    lr: float = 2.5e-4
    clip: float = 1e-4
    curvature_reg: float = 2e3
    smoothness_reg: float = 2e3
    volume_reg: float = 1e1
    l2_reg: float = 2e6
    decay_target: float = 0.01
    min_eval_loss: float | None = 0.05
    checkpoint: int = 100
    order: int = 1
    mass: str = "lumped"
    eig_tol: float = 1e-6
    length_unit_m: float = 1.0
    seed: int = 0

    def __post_init__(self):
        if not self.evals or any(int(n) < 1 for n in self.evals):
            raise InputError(f"evals must be positive eigenvalue counts, got {self.evals!r}.")
        if self.steps < 1 or self.checkpoint < 1:
            raise InputError(
                f"steps and checkpoint must be >= 1, got {self.steps}, {self.checkpoint}."
            )
        if not (self.lr > 0 and self.clip > 0 and self.length_unit_m > 0):
            raise InputError("lr, clip and length_unit_m must be positive.")
        if self.mass not in MASS_TYPES:
            raise InputError(f"mass must be one of {MASS_TYPES}, got {self.mass!r}.")


class MeshOperators:
    """Fixed connectivity data and the shape-dependent operators of the regularisers."""

    def __init__(self, faces: np.ndarray, n: int):
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.faces = torch.as_tensor(faces)
        self.closed = boundary_dofs(faces, n, 1).size == 0
        self.volume_sign = 1.0
        e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        e = np.unique(np.sort(e, axis=1), axis=0)
        self.edges = torch.as_tensor(e, dtype=torch.long)
        deg = np.bincount(e.ravel(), minlength=n).astype(np.float64)
        self.degree = torch.as_tensor(deg)[:, None]

    def umbrella(self, u: torch.Tensor) -> torch.Tensor:
        """``(D⁻¹A − I) u``: mean of the neighbours minus the vertex."""
        i, j = self.edges[:, 0], self.edges[:, 1]
        s = torch.zeros_like(u).index_add_(0, i, u[j]).index_add_(0, j, u[i])
        return s / self.degree - u

    def cotan_apply(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``L(x) u`` with the P1 (cotangent) stiffness matrix of the shape ``x``."""
        f = self.faces
        out = torch.zeros_like(u)
        for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            # Edge (a, b) gets ½ cot of the angle at c.
            p, q = x[f[:, a]] - x[f[:, c]], x[f[:, b]] - x[f[:, c]]
            w = 0.5 * (p * q).sum(-1) / torch.linalg.cross(p, q).norm(dim=-1)
            d = w[:, None] * (u[f[:, a]] - u[f[:, b]])
            out = out.index_add(0, f[:, a], d).index_add(0, f[:, b], -d)
        return out

    def vertex_areas(self, x: torch.Tensor) -> torch.Tensor:
        """Barycentric vertex areas (lumped P1 mass), shape (n, 1)."""
        f = self.faces
        area = 0.5 * torch.linalg.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]).norm(
            dim=-1
        )
        a = torch.zeros(x.shape[0], dtype=x.dtype).index_add(
            0, f.ravel(), (area / 3).repeat_interleave(3)
        )
        return a[:, None]

    def signed_volume(self, x: torch.Tensor) -> torch.Tensor:
        """Signed enclosed volume ``Σ_T c_T · (e_1 × e_2) / 6`` of the faces as ordered.

        Positive for outward-oriented faces of a closed mesh; on an open mesh it depends on
        the origin (no enclosed volume), so :meth:`volume` is 0 there.
        """
        t1, t2, t3 = (x[self.faces[:, i]] for i in range(3))
        xp = torch.linalg.cross(t2 - t1, t3 - t2)
        return (xp * (t1 + t2 + t3) / 3).sum() / 6

    def orient_volume(self, x0: torch.Tensor) -> None:
        """Fix the sign of :meth:`volume` so that the start shape ``x0`` has ``V > 0``."""
        if self.closed:
            self.volume_sign = 1.0 if float(self.signed_volume(x0)) >= 0 else -1.0

    def volume(self, x: torch.Tensor) -> torch.Tensor:
        """Enclosed volume, oriented by :meth:`orient_volume`; 0 for an open mesh."""
        if not self.closed:
            return x.sum() * 0.0
        return self.volume_sign * self.signed_volume(x)


def isospectral_terms(x0, dx, target, n, decay, cfg, ops, faces):
    """The weighted loss terms of the module docstring (metre units), as a dict of tensors."""
    x = x0 + dx
    lam = fem_eigenvalues(x, faces, n, order=cfg.order, mass=cfg.mass, tol=cfg.eig_tol)
    return _weighted_terms(x, dx, lam, target, n, decay, cfg, ops)


def _weighted_terms(x, dx, lam, target, n, decay, cfg, ops):
    """The loss terms given the eigenvalues ``lam`` of ``x = x0 + dx``."""
    i = torch.arange(1, n + 1, dtype=x.dtype)
    terms = {
        "spectral": 1e2 * 0.5 * (((lam - target[:n]) / i) ** 2).sum() / n,
        "curvature": cfg.curvature_reg * decay * 0.5 * ops.umbrella(dx).pow(2).sum(),
        "smoothness": cfg.smoothness_reg * decay * 0.5 * ops.cotan_apply(x, dx).pow(2).sum(),
        "volume": -cfg.volume_reg * decay * ops.volume(x),
        "l2": cfg.l2_reg * 0.5 * (ops.vertex_areas(x) * dx).pow(2).sum(),
    }
    return terms


def isospectralize(
    vertices,
    faces,
    target_evals,
    config: IsospectralizationConfig | None = None,
    callback: Callable[[int, dict], None] | None = None,
) -> IsospectralizationResult:
    """Deform ``vertices`` until the mesh's first eigenvalues match ``target_evals``.

    Parameters
    ----------
    vertices : array_like, float, shape (n, 3) or (n, 2)
        Initial shape ``X₀`` (e.g. the training mean shape or a network's prediction), in
        the length unit of ``config.length_unit_m``. Planar ``(n, 2)`` input is optimised in
        the plane by :func:`~spec2shape.baselines.planar_isospectralization.
        isospectralize_planar` (``config`` must then be a ``PlanarIsospectralizationConfig``
        or None).
    faces : array_like, int, shape (m, 3)
        Triangles of a connected mesh.
    target_evals : array_like, float, shape (K,)
        Target ``μ_1..μ_K`` (constant mode excluded), in 1/unit²; ``K ≥ max(config.evals)``.
    config : IsospectralizationConfig, optional
        Defaults: the authors' settings (module docstring).
    callback : callable, optional
        ``callback(index, row)`` after every valid step with its history row (index counts
        the rows over all stages), e.g. to drive a progress bar.

    Returns
    -------
    IsospectralizationResult

    Raises
    ------
    ValueError
        Invalid mesh, too few target values, or a config of the other dimension.
    """
    v, f = validate_mesh(vertices, faces, source="isospectralize")
    if v.shape[1] == 2:
        from spec2shape.baselines.planar_isospectralization import (
            PlanarIsospectralizationConfig,
            isospectralize_planar,
        )

        if config is not None and not isinstance(config, PlanarIsospectralizationConfig):
            raise InputError(
                "isospectralize: planar (n, 2) vertices are optimised in the plane and need a "
                f"PlanarIsospectralizationConfig (or None), got {type(config).__name__}."
            )
        return isospectralize_planar(v, f, target_evals, config, callback)
    cfg = config or IsospectralizationConfig()
    if not isinstance(cfg, IsospectralizationConfig):
        raise InputError(
            "isospectralize: surfaces in R³ need an IsospectralizationConfig, got "
            f"{type(cfg).__name__} (the planar settings apply to (n, 2) vertices only)."
        )
    mu = np.asarray(target_evals, dtype=np.float64).ravel()
    if mu.size < max(cfg.evals) or not np.all(np.isfinite(mu)):
        raise InputError(
            f"isospectralize: target_evals needs {max(cfg.evals)} finite values (the largest "
            f"stage of config.evals), got {mu.size}; pass more eigenvalues or lower the stages."
        )
    scale = cfg.length_unit_m
    target = torch.as_tensor(mu / scale**2)
    ops = MeshOperators(f, v.shape[0])
    x_cur = torch.as_tensor(v * scale)
    ops.orient_volume(x_cur)
    if not ops.closed and cfg.volume_reg > 0:
        log.warning(
            "isospectralize: the mesh is open, so it encloses no volume; the volume term "
            "(volume_reg=%g) is off.",
            cfg.volume_reg,
        )
    rng = np.random.default_rng(cfg.seed)
    history: list[dict] = []
    restarts = 0
    start = time.perf_counter()
    for n in cfg.evals:
        x0 = x_cur.clone()
        dx = torch.zeros_like(x0, requires_grad=True)
        opt = torch.optim.Adam([dx], lr=cfg.lr)
        for step in range(cfg.steps):
            decay = cosine_decay(step + 1, cfg.steps, cfg.decay_target)
            x = x0 + dx
            try:
                lam = fem_eigenvalues(x, f, n, order=cfg.order, mass=cfg.mass, tol=cfg.eig_tol)
            except EIGENSOLVE_ERRORS as err:
                log.warning(
                    "isospectralize: step %d of stage %d: eigensolve failed (%s)", step, n, err
                )
                ok = False
            else:
                terms = _weighted_terms(x, dx, lam, target, n, decay, cfg, ops)
                total = sum(terms.values())
                ok = bool(torch.isfinite(total))
            if not ok:
                restarts += 1
                x0 = (x0 + dx.detach()) + torch.as_tensor(rng.random(x0.shape) - 0.5) * 1e-3
                dx = torch.zeros_like(x0, requires_grad=True)
                opt = torch.optim.Adam([dx], lr=cfg.lr)
                continue
            x_cur = (x0 + dx).detach()
            row = {"stage": n, "step": step, "total": total.item()}
            row.update({k: t.item() for k, t in terms.items()})
            history.append(row)
            if callback is not None:
                callback(len(history) - 1, row)
            spectral = row["spectral"]
            due = step % cfg.checkpoint == 0 or step == cfg.steps - 1
            if due and cfg.min_eval_loss is not None and spectral < cfg.min_eval_loss:
                log.info(
                    "isospectralize: stage %d stopped at step %d (spectral %.3g)", n, step, spectral
                )
                break
            opt.zero_grad()
            total.backward()
            with torch.no_grad():
                dx.grad.clamp_(-cfg.clip, cfg.clip)
            opt.step()
        else:
            x_cur = (x0 + dx).detach()
        if not history or history[-1]["stage"] != n:
            raise RuntimeError(
                f"isospectralize: every one of the {cfg.steps} steps of stage {n} failed "
                f"({restarts} restarts so far; the warnings above give the eigensolver's "
                "reasons); check the start mesh (spectral.mesh_spectrum on it) or lower lr."
            )
        log.info("isospectralize: stage %d done, spectral term %.4g", n, history[-1]["spectral"])
    seconds = time.perf_counter() - start
    n = cfg.evals[-1]
    with torch.no_grad():
        lam = fem_eigenvalues(x_cur, f, n, order=cfg.order, mass=cfg.mass, tol=cfg.eig_tol)
    evals = lam.numpy() * scale**2  # back to 1/unit²
    return IsospectralizationResult(
        vertices=x_cur.numpy() / scale,
        history=history,
        seconds=seconds,
        restarts=restarts,
        config=asdict(cfg),
        evals=evals,
        rel_error=mean_relative_error(evals, mu),
    )
