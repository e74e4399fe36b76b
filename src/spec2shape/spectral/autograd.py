"""Differentiable Laplace–Beltrami eigenvalues of a triangle mesh (torch autograd layer).

Forward: the eigenvalues ``λ_1 ≤ … ≤ λ_k`` of the FEM pencil ``K(X) φ = λ M(X) φ``
(:func:`spec2shape.spectral.fem.fem_matrices`) under natural (Neumann: the ``k`` smallest
non-zero, the constant mode excluded) or Dirichlet boundary conditions (the ``k`` smallest
of the pencil restricted to the interior nodes), by
:func:`spec2shape.spectral.boundary.pencil_eigenpairs`, in float64 whatever the input dtype.

Backward: for a simple eigenvalue with ``M``-normalised eigenvector ``φ`` (``φᵀ M φ = 1``),
differentiating ``K φ = λ M φ`` and multiplying by ``φᵀ`` gives

    dλ = φᵀ (dK − λ dM) φ,

so no derivative of ``φ`` is needed. With Dirichlet conditions ``φ`` is zero on the
removed boundary nodes and the formula holds with the full matrices: the restricted pencil
is a submatrix of the full one, and the constraint does not move with ``X``. Both matrices
are sums of element matrices that depend only on each triangle's first fundamental form
``g = Jᵀ J`` (``J = [x1 − x0, x2 − x0]``, see :mod:`spec2shape.spectral.fem`):

    K_T = w11 Ŝ_ξξ + w12 (Ŝ_ξη + Ŝ_ξηᵀ) + w22 Ŝ_ηη,   M_T = s M̂,
    s = √det g,   (w11, w12, w22) = (g22, −g12, g11) / s,

so ``φᵀ (dK − λ dM) φ = Σ_T [a_ξξ dw11 + a_mix dw12 + a_ηη dw22 − λ m ds]`` with the
per-triangle scalars ``a = φ_Tᵀ Ŝ φ_T`` and ``m = φ_Tᵀ M̂ φ_T`` of the element's local
eigenvector values ``φ_T``. The backward pass contracts these with the incoming gradient
over the ``k`` eigenvalues first (one number per triangle and coefficient), then applies the
closed-form derivatives of ``(w11, w12, w22, s)`` with respect to ``g`` and of ``g`` with
respect to the three vertices; everything is vectorised over triangles. The cost is one
gather of ``φ`` per element (``m × nloc × k``) — negligible next to the eigensolve.

Mass matrix. ``mass="consistent"`` is the Galerkin ``M``; ``mass="lumped"`` (P1 only) is
its row-sum diagonal, the barycentric vertex areas ``A_T / 3`` used by cotangent-Laplacian
codes (Cosmo et al. 2019); then ``m = Σ_a r_a φ_a²`` with ``r`` the row sums of ``M̂``.
Row-sum lumping of P2/P3 elements gives zero or negative vertex masses, so it is refused.

Repeated eigenvalues. The derivative of an eigenvalue of multiplicity ``c > 1`` is not
defined (the cluster splits along directions that depend on the perturbation); only
symmetric functions of the cluster are differentiable. Eigenvalues whose relative gap to
the previous one is below ``cluster_rtol`` are grouped and each member gets the gradient
of the cluster *mean* ``(λ_j + … + λ_{j+c−1}) / c`` (the trace of the projected
perturbation divided by ``c``, independent of the basis the solver returned). For simple
eigenvalues that is the exact derivative. A loss that treats the members of a cluster
symmetrically (e.g. the sum of their misfits to equal targets) is therefore differentiated
exactly; anything else gets the derivative of its cluster-averaged version.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import torch

from spec2shape.errors import InputError
from spec2shape.spectral.block_krylov import BLOCK_RTOL
from spec2shape.spectral.boundary import check_boundary, pencil_eigenpairs
from spec2shape.spectral.eigs import BLOCK_MIN_DOFS
from spec2shape.spectral.fem import _local_to_global, fem_matrices, reference_matrices

__all__ = ["FEMEigenvalues", "MASS_TYPES", "fem_eigenvalues", "fem_pencil", "solver_tol"]

MASS_TYPES = ("consistent", "lumped")


def fem_pencil(vertices, faces, order: int = 1, mass: str = "consistent"):
    """``(K, M)`` of :func:`~spec2shape.spectral.fem.fem_matrices`, ``M`` optionally lumped.

    Parameters
    ----------
    vertices : array_like, float, shape (n, 3) or (n, 2)
    faces : array_like, int, shape (m, 3)
    order : {1, 2, 3}
    mass : {"consistent", "lumped"}
        ``"lumped"``: ``M`` replaced by the diagonal of its row sums (P1 only: the
        barycentric vertex areas).

    Returns
    -------
    K, M : scipy.sparse.csr_matrix, float64, shape (n_dofs, n_dofs)
    """
    if mass not in MASS_TYPES:
        raise InputError(f"mass must be one of {MASS_TYPES}, got {mass!r}.")
    if mass == "lumped" and order != 1:
        raise InputError(
            f"mass='lumped' needs order=1 (row-sum lumping of P{order} elements gives "
            "zero or negative vertex masses); use mass='consistent'."
        )
    K, M = fem_matrices(vertices, faces, order=order)
    if mass == "lumped":
        M = sp.diags(np.asarray(M.sum(axis=1)).ravel()).tocsr()
    return K, M


def _clusters(evals: np.ndarray, rtol: float) -> np.ndarray:
    """(k, k) averaging matrix over groups of consecutive eigenvalues closer than ``rtol``."""
    k = evals.size
    gaps = np.diff(evals) > rtol * np.maximum(np.abs(evals[1:]), np.finfo(float).tiny)
    labels = np.concatenate([[0], np.cumsum(gaps)])
    same = labels[:, None] == labels[None, :]
    return same / same.sum(axis=0, keepdims=True) if k else same.astype(float)


def _vertex_gradient(v, f, c11, c12, c22, cs) -> np.ndarray:
    """Gradient w.r.t. the vertices of ``Σ_T c11 w11 + c12 w12 + c22 w22 + cs s``.

    ``(w11, w12, w22, s)`` are the element-matrix coefficients of the module docstring,
    functions of ``g = Jᵀ J``; all ``c`` are (m,) arrays.
    """
    e1 = v[f[:, 1]] - v[f[:, 0]]
    e2 = v[f[:, 2]] - v[f[:, 0]]
    g11 = np.einsum("ij,ij->i", e1, e1)
    g12 = np.einsum("ij,ij->i", e1, e2)
    g22 = np.einsum("ij,ij->i", e2, e2)
    s = np.sqrt(g11 * g22 - g12 * g12)
    s3 = s**3
    # ∂s/∂g = (g22, −2 g12, g11) / (2 s) for (g11, g12, g22); w = (g22, −g12, g11) / s.
    ds = (g22 / (2 * s), -g12 / s, g11 / (2 * s))
    dw11 = (-g22 * g22 / (2 * s3), g22 * g12 / s3, 1 / s - g22 * g11 / (2 * s3))
    dw12 = (g12 * g22 / (2 * s3), -1 / s - g12 * g12 / s3, g12 * g11 / (2 * s3))
    dw22 = (1 / s - g11 * g22 / (2 * s3), g11 * g12 / s3, -g11 * g11 / (2 * s3))
    G11, G12, G22 = (c11 * dw11[i] + c12 * dw12[i] + c22 * dw22[i] + cs * ds[i] for i in range(3))
    # g11 = e1·e1, g12 = e1·e2, g22 = e2·e2.
    de1 = 2 * G11[:, None] * e1 + G12[:, None] * e2
    de2 = 2 * G22[:, None] * e2 + G12[:, None] * e1
    grad = np.zeros_like(v)
    np.add.at(grad, f[:, 1], de1)
    np.add.at(grad, f[:, 2], de2)
    np.add.at(grad, f[:, 0], -(de1 + de2))
    return grad


class FEMEigenvalues(torch.autograd.Function):
    """``λ_1..λ_k(X)`` of the FEM pencil with the analytic backward of the module docstring.

    Use through :func:`fem_eigenvalues`; ``apply(vertices, faces, k, order, mass,
    cluster_rtol, tol, boundary)`` with ``faces`` an int64 numpy array.
    """

    @staticmethod
    def forward(ctx, vertices, faces, k, order, mass, cluster_rtol, tol, boundary):
        v = vertices.detach().cpu().double().numpy()
        K, M = fem_pencil(v, faces, order=order, mass=mass)
        tol = solver_tol(tol, K.shape[0])
        evals, evecs = pencil_eigenpairs(
            K, M, k, faces, v.shape[0], order, boundary, tol=tol, where="fem_eigenvalues"
        )
        ctx.save_for_backward(vertices)
        ctx.fem = (v, faces, order, mass, cluster_rtol, evals, evecs)
        return torch.as_tensor(evals, dtype=vertices.dtype, device=vertices.device)

    @staticmethod
    def backward(ctx, grad_evals):
        (vertices,) = ctx.saved_tensors
        v, f, order, mass, rtol, evals, evecs = ctx.fem
        g = grad_evals.detach().cpu().double().numpy()
        mass_ref, s_xx, s_xy, s_yy = reference_matrices(order)
        dofs, _ = _local_to_global(f, v.shape[0], order)
        phi = evecs[dofs]  # (m, nloc, k): local values of every eigenvector
        a11 = np.einsum("tak,ab,tbk->tk", phi, s_xx, phi)
        a12 = np.einsum("tak,ab,tbk->tk", phi, s_xy + s_xy.T, phi)
        a22 = np.einsum("tak,ab,tbk->tk", phi, s_yy, phi)
        if mass == "lumped":
            am = np.einsum("tak,a->tk", phi * phi, mass_ref.sum(axis=1))
        else:
            am = np.einsum("tak,ab,tbk->tk", phi, mass_ref, phi)
        # Cluster means (exact for simple eigenvalues), then contract with the upstream
        # gradient: one coefficient per triangle and element-matrix term.
        avg = _clusters(evals, rtol)
        w = avg @ g  # each eigenvalue's gradient weight spread over its cluster
        lam = evals @ avg  # cluster-mean eigenvalues (= evals when simple)
        grad = _vertex_gradient(v, f, a11 @ w, a12 @ w, a22 @ w, -(am @ (w * lam)))
        out = torch.as_tensor(grad, dtype=vertices.dtype, device=vertices.device)
        return out, None, None, None, None, None, None, None


def solver_tol(tol: float, n_dofs: int) -> float:
    """The residual tolerance actually passed to the eigensolver for a requested ``tol``.

    :func:`~spec2shape.spectral.eigs.smallest_eigenpairs` uses its block method for pencils
    of ``n_dofs ≥ BLOCK_MIN_DOFS``, and that method ends with a backward-error check at a
    fixed ~1e-8, independent of ``tol``: a looser ``tol`` lets the iteration stop at Ritz
    residuals the check then rejects, and the solver falls back to ARPACK (measured on a P3
    face pencil: 12 s instead of 3 s per solve). On those pencils the tolerance is therefore
    capped at the block method's own ``BLOCK_RTOL`` (1e-8), which the check honours; on
    smaller pencils (ARPACK or dense) ``tol`` is passed through.

    Parameters
    ----------
    tol : float
        Requested relative residual tolerance (0: the solver's default).
    n_dofs : int
        Size of the pencil before any Dirichlet restriction.

    Returns
    -------
    float
    """
    if n_dofs >= BLOCK_MIN_DOFS and tol > 0:
        return min(tol, BLOCK_RTOL)
    return tol


def fem_eigenvalues(
    vertices: torch.Tensor,
    faces,
    k: int,
    *,
    order: int = 1,
    mass: str = "consistent",
    cluster_rtol: float = 1e-8,
    tol: float = 0.0,
    boundary: str = "neumann",
) -> torch.Tensor:
    """The first ``k`` Laplace–Beltrami eigenvalues, differentiable in ``vertices``.

    Parameters
    ----------
    vertices : torch.Tensor, float, shape (n, 3) or (n, 2)
        Vertex positions (length unit L); any float dtype (solved in float64, returned in
        the input dtype).
    faces : array_like or torch.Tensor, int, shape (m, 3)
        Triangles of a connected mesh (one zero Neumann eigenvalue).
    k : int
        Number of eigenvalues, ``k + 1 ≤`` number of FEM degrees of freedom (Dirichlet:
        ``k ≤`` number of interior degrees of freedom).
    order : {1, 2, 3}
        Lagrange element degree.
    mass : {"consistent", "lumped"}
        Mass matrix (``"lumped"``: P1 only, barycentric vertex areas).
    cluster_rtol : float
        Relative gap below which neighbouring eigenvalues count as one repeated eigenvalue
        and get the gradient of their mean (module docstring).
    tol : float
        Residual tolerance of the eigensolver (see :func:`smallest_eigenpairs`; 0: machine
        precision). Eigenvalue errors are of the order of ``tol²`` relative, so 1e-6 loses
        nothing visible in an optimisation and saves ARPACK iterations (P1 meshes). On
        pencils of ≥ ``BLOCK_MIN_DOFS`` it is capped at the block method's 1e-8 (see
        :func:`solver_tol`), so the fast block path is kept.
    boundary : {"neumann", "dirichlet"}
        Boundary condition on the mesh's boundary edges (:mod:`spec2shape.spectral.
        boundary`): Neumann λ1..λk are the smallest non-zero eigenvalues, Dirichlet the
        smallest; ``"dirichlet"`` on a closed mesh is an error.

    Returns
    -------
    evals : torch.Tensor, shape (k,)
        ``λ_1 ≤ … ≤ λ_k`` in units 1/L²; backward is the analytic simple-eigenvalue
        derivative ``φᵀ (dK − λ dM) φ``.
    """
    if not isinstance(vertices, torch.Tensor) or not vertices.is_floating_point():
        raise TypeError("fem_eigenvalues: vertices must be a floating-point torch.Tensor.")
    if vertices.ndim != 2 or vertices.shape[1] not in (2, 3):
        raise InputError(
            f"fem_eigenvalues: vertices must have shape (n, 2) or (n, 3), got "
            f"{tuple(vertices.shape)}; call it once per shape of a batch."
        )
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"fem_eigenvalues: k must be a positive integer, got {k!r}.")
    check_boundary(boundary, "fem_eigenvalues")
    f = faces.detach().cpu().numpy() if isinstance(faces, torch.Tensor) else np.asarray(faces)
    return FEMEigenvalues.apply(
        vertices, f.astype(np.int64), int(k), order, mass, cluster_rtol, float(tol), boundary
    )
