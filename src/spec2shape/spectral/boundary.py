"""Boundary conditions of the Laplacian eigenproblem: Neumann (natural) or Dirichlet.

On a surface ``S`` (or planar domain) with boundary ``∂S`` the eigenproblem ``-Δu = λu``
needs a condition on ``∂S``:

* **Neumann** ``∂u/∂n = 0``: natural in the weak form ``∫ ∇u·∇v = λ ∫ uv`` over all of the
  Lagrange space, so nothing is removed from the FEM pencil ``(K, M)``
  (:func:`spec2shape.spectral.fem.fem_matrices`). On a connected mesh the constants are
  ``K``'s null space, ``λ0 = 0``; **λ1..λk are the k smallest non-zero eigenvalues** (the
  constant mode is excluded). Closed meshes have no boundary and get this spectrum.
* **Dirichlet** ``u = 0`` on ``∂S``: the trial and test functions vanish on the boundary, so
  every Lagrange node on a boundary edge — its two vertices and, for P2/P3, its edge nodes —
  is removed: the pencil is ``(K_II, M_II)`` over the interior nodes ``I``. ``K_II`` is
  positive definite (a connected mesh with a non-empty boundary has no constant mode), so
  **λ1..λk are the k smallest eigenvalues, all positive**; nothing is excluded. A closed
  mesh has no boundary nodes, so a Dirichlet request there is an error rather than a silent
  Neumann spectrum.

Boundary edges are the edges of exactly one face (:func:`boundary_dofs`). The eigenvectors
are returned on the full node set with zeros on the removed nodes, so that
``φᵀ (dK − λ dM) φ`` over the full matrices is the eigenvalue derivative in both cases: the
restricted matrices are submatrices of the full ones, and the constraint ``φ = 0`` on the
boundary does not depend on the vertex positions (:mod:`spec2shape.spectral.autograd`).

:func:`pencil_eigenpairs` is the one place where the boundary condition turns a pencil
into eigenpairs; the mesh, planar and autograd paths all call it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from spec2shape.errors import ConfigError, InputError
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import _check_order, mesh_edges

__all__ = ["BOUNDARY_CONDITIONS", "boundary_dofs", "check_boundary", "pencil_eigenpairs"]

BOUNDARY_CONDITIONS = ("neumann", "dirichlet")


def check_boundary(boundary, where: str) -> str:
    """Return ``boundary`` if it is one of :data:`BOUNDARY_CONDITIONS`, else raise.

    Parameters
    ----------
    boundary : str
    where : str
        Name of the calling function, used in the error message.
    """
    if boundary not in BOUNDARY_CONDITIONS:
        raise ConfigError(
            f"{where}: boundary must be one of {BOUNDARY_CONDITIONS}, got {boundary!r}."
        )
    return boundary


def boundary_dofs(faces: np.ndarray, n_vertices: int, order: int) -> np.ndarray:
    """Global Lagrange nodes lying on boundary edges (edges of exactly one face).

    Parameters
    ----------
    faces : ndarray, int64, shape (m, 3)
    n_vertices : int
    order : {1, 2, 3}
        Element degree; numbering of :func:`spec2shape.spectral.fem.fem_matrices` (vertex
        nodes, then ``order - 1`` nodes per edge in sorted edge order, then face nodes).

    Returns
    -------
    nodes : ndarray, int64, shape (b,)
        Sorted node indices: the vertices of boundary edges and their edge nodes; empty for
        a closed mesh.
    """
    order = _check_order(order)
    faces = np.asarray(faces, dtype=np.int64)
    edges, face_edges = mesh_edges(faces, n_vertices)
    on_boundary = np.flatnonzero(np.bincount(face_edges.ravel(), minlength=edges.shape[0]) == 1)
    vertex_nodes = np.unique(edges[on_boundary])
    edge_nodes = (
        n_vertices + (order - 1) * on_boundary[:, None] + np.arange(order - 1)[None, :]
    ).ravel()
    return np.concatenate([vertex_nodes, np.sort(edge_nodes)])


def pencil_eigenpairs(
    K: sp.spmatrix,
    M: sp.spmatrix,
    k: int,
    faces: np.ndarray,
    n_vertices: int,
    order: int,
    boundary: str = "neumann",
    *,
    tol: float = 0.0,
    where: str = "pencil_eigenpairs",
) -> tuple[np.ndarray, np.ndarray]:
    """λ1..λk and eigenvectors of the FEM pencil under the given boundary condition.

    Parameters
    ----------
    K, M : scipy.sparse matrix, float64, shape (N, N)
        Full stiffness and mass matrices of ``faces`` at degree ``order`` (``M`` may be the
        lumped one).
    k : int
        Number of eigenvalues.
    faces : ndarray, int64, shape (m, 3)
        Triangles of a connected mesh.
    n_vertices : int
    order : {1, 2, 3}
    boundary : {"neumann", "dirichlet"}
        See the module docstring for which eigenvalues λ1..λk are in each case.
    tol : float
        Passed to :func:`spec2shape.spectral.eigs.smallest_eigenpairs`.
    where : str
        Caller's name for error messages.

    Returns
    -------
    evals : ndarray, float64, shape (k,)
        Ascending, units of ``K / M`` (1/L²).
    evecs : ndarray, float64, shape (N, k)
        ``M``-orthonormal eigenvectors on all nodes, zero on the Dirichlet nodes.

    Raises
    ------
    ValueError
        (:class:`~spec2shape.errors.ConfigError`) unknown ``boundary``;
        (:class:`~spec2shape.errors.InputError`) ``"dirichlet"`` on a mesh without boundary
        edges, or ``k`` too large for the (remaining) degrees of freedom.
    """
    check_boundary(boundary, where)
    N = K.shape[0]
    if boundary == "neumann":
        if k + 1 > N:
            raise InputError(
                f"{where}: k={k} is too large: the P{order} discretisation has {N} degrees of "
                f"freedom, so at most k={N - 1} non-zero Neumann eigenvalues; lower k, raise "
                "order or refine the mesh."
            )
        return smallest_eigenpairs(K, M, k, tol=tol, nullspace=np.ones(N))
    fixed = boundary_dofs(faces, n_vertices, order)
    if fixed.size == 0:
        raise InputError(
            f"{where}: boundary='dirichlet' needs a mesh with a boundary, but every edge of "
            "this mesh has two faces (a closed surface); use boundary='neumann' (the closed "
            "surface's spectrum) or cut the mesh open."
        )
    free = np.setdiff1d(np.arange(N), fixed)
    if k > free.size:
        raise InputError(
            f"{where}: k={k} is too large: with boundary='dirichlet' the P{order} "
            f"discretisation keeps {free.size} interior degrees of freedom ({fixed.size} "
            f"boundary nodes removed); lower k, raise order or refine the mesh."
        )
    K, M = sp.csr_matrix(K), sp.csr_matrix(M)
    evals, sub = smallest_eigenpairs(K[free][:, free], M[free][:, free], k, tol=tol)
    evecs = np.zeros((N, k))
    evecs[free] = sub
    return evals, evecs
