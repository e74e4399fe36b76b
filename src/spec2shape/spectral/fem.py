"""Lagrange P1/P2/P3 finite elements for the Laplace–Beltrami operator on triangle meshes.

The weak form of ``-Δ u = λ u`` with natural (Neumann) boundary conditions on a surface
``S`` made of flat triangles is

    ∫_S ∇u · ∇v dA = λ ∫_S u v dA     for all v,

which, in a Lagrange basis ``{φ_i}`` of continuous piecewise polynomials of degree ``p``,
becomes the generalised eigenproblem ``K φ = λ M φ`` with the stiffness matrix
``K_ij = ∫ ∇φ_i · ∇φ_j`` and the consistent mass matrix ``M_ij = ∫ φ_i φ_j``
(Reuter et al. 2009, Sec. 4.1).

Reference element
-----------------
The reference triangle ``T̂ = {(ξ, η): ξ, η ≥ 0, ξ + η ≤ 1}`` carries the Lagrange nodes at
the barycentric lattice points ``(i, j, l) / p`` with ``i + j + l = p``. Local node order:
the three vertices ``(0,0), (1,0), (0,1)``; then, for each local edge ``(0,1), (1,2),
(2,0)`` in turn, its ``p - 1`` interior lattice points walking from the edge's first to its
second vertex; then (``p = 3``) the centroid. The nodal basis is obtained by inverting the
monomial Vandermonde matrix in exact rational arithmetic, and the reference integrals
follow exactly from ``∫_T̂ ξ^a η^b = a! b! / (a + b + 2)!``.

Mapping to a mesh triangle
--------------------------
Triangle ``(x0, x1, x2)`` in R^d (d = 2 or 3) is the image of ``x(ξ, η) = x0 + ξ e1 + η e2``
with ``e1 = x1 - x0``, ``e2 = x2 - x0``. With the Jacobian ``J = [e1 e2]`` (d × 2) and the
first fundamental form ``g = Jᵀ J``, the surface gradient of a pulled-back function is
``∇u = J g⁻¹ ∇_ξ u`` and ``dA = √det g dξ dη``, so

    K_T = √det g · Σ_ab (g⁻¹)_ab Ŝ_ab,      M_T = √det g · M̂,

with ``Ŝ_ab = ∫_T̂ ∂_a φ̂ ∂_b φ̂ᵀ`` and ``M̂ = ∫_T̂ φ̂ φ̂ᵀ``. This is exact for flat triangles
in any ambient dimension.

Global numbering
----------------
Vertex nodes first (the ``n_vertices`` input vertices, in input order); then ``p - 1`` nodes
per edge, edges sorted lexicographically by ``(lo, hi)`` vertex index and each edge's nodes
ordered from ``lo`` towards ``hi`` (so both triangles sharing an edge agree); then one
interior node per triangle (``p = 3``), in face order.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache

import numpy as np
import scipy.sparse as sp

from spec2shape.errors import InputError
from spec2shape.geometry.checks import validate_mesh

__all__ = ["fem_matrices", "lagrange_nodes", "mesh_edges", "n_dofs", "reference_matrices"]

SUPPORTED_ORDERS = (1, 2, 3)


def _check_order(order) -> int:
    if order not in SUPPORTED_ORDERS:
        raise InputError(
            f"FEM order must be one of {SUPPORTED_ORDERS} (Lagrange P1/P2/P3), got {order!r}."
        )
    return int(order)


def _reference_lattice(order: int) -> list[tuple[Fraction, Fraction]]:
    """Reference ``(ξ, η)`` coordinates of the local nodes in local order."""
    p = order
    corners = [(Fraction(0), Fraction(0)), (Fraction(1), Fraction(0)), (Fraction(0), Fraction(1))]
    nodes = list(corners)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        for k in range(1, p):
            t = Fraction(k, p)
            nodes.append(tuple((1 - t) * corners[a][c] + t * corners[b][c] for c in range(2)))
    if p == 3:
        nodes.append((Fraction(1, 3), Fraction(1, 3)))
    return nodes


def _solve_exact(a: list[list[Fraction]]) -> list[list[Fraction]]:
    """Inverse of a small non-singular rational matrix by Gauss–Jordan elimination."""
    n = len(a)
    aug = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        piv = next(r for r in range(col, n) if aug[r][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        inv_p = 1 / aug[col][col]
        aug[col] = [x * inv_p for x in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0:
                fac = aug[r][col]
                aug[r] = [x - fac * y for x, y in zip(aug[r], aug[col], strict=True)]
    return [row[n:] for row in aug]


def _monomial_integral(a: int, b: int) -> Fraction:
    """Exact ``∫_T̂ ξ^a η^b dξ dη = a! b! / (a + b + 2)!``."""
    return Fraction(math.factorial(a) * math.factorial(b), math.factorial(a + b + 2))


@cache
def reference_matrices(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact reference-element matrices of the degree-``order`` Lagrange triangle.

    Parameters
    ----------
    order : {1, 2, 3}

    Returns
    -------
    mass : ndarray, float64, shape (nloc, nloc)
        ``∫_T̂ φ̂_i φ̂_j``; ``nloc = (order + 1)(order + 2) / 2``.
    s_xx, s_xy, s_yy : ndarray, float64, shape (nloc, nloc)
        ``∫_T̂ ∂_ξ φ̂_i ∂_ξ φ̂_j``, ``∫_T̂ ∂_ξ φ̂_i ∂_η φ̂_j``, ``∫_T̂ ∂_η φ̂_i ∂_η φ̂_j``
        (``s_xy`` is not symmetric; the ``η ξ`` block is its transpose).
    """
    p = _check_order(order)
    monos = [(a, d - a) for d in range(p + 1) for a in range(d, -1, -1)]
    nodes = _reference_lattice(p)
    vander = [[x**a * y**b for (a, b) in monos] for (x, y) in nodes]
    # Column j of the inverse holds the monomial coefficients of basis function j.
    coef = _solve_exact(vander)
    nloc = len(nodes)

    def poly(j):
        return {monos[m]: coef[m][j] for m in range(nloc) if coef[m][j] != 0}

    def deriv(pol, axis):
        out = {}
        for (a, b), c in pol.items():
            e = (a, b)[axis]
            if e:
                key = (a - 1, b) if axis == 0 else (a, b - 1)
                out[key] = out.get(key, 0) + c * e
        return out

    def inner(p1, p2):
        return sum(
            (c1 * c2 * _monomial_integral(a1 + a2, b1 + b2))
            for (a1, b1), c1 in p1.items()
            for (a2, b2), c2 in p2.items()
        )

    basis = [poly(j) for j in range(nloc)]
    dx = [deriv(q, 0) for q in basis]
    dy = [deriv(q, 1) for q in basis]

    def table(u, w):
        return np.array([[float(inner(u[i], w[j])) for j in range(nloc)] for i in range(nloc)])

    return table(basis, basis), table(dx, dx), table(dx, dy), table(dy, dy)


def mesh_edges(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges and the edge of every face side.

    Parameters
    ----------
    faces : ndarray, int64, shape (m, 3)
    n_vertices : int

    Returns
    -------
    edges : ndarray, int64, shape (n_edges, 2)
        ``(lo, hi)`` with ``lo < hi``, sorted lexicographically.
    face_edges : ndarray, int64, shape (m, 3)
        Edge index of side ``j`` of each face; side ``j`` joins local vertices ``j`` and
        ``(j + 1) % 3``.
    """
    a = faces
    b = np.roll(faces, -1, axis=1)
    key = np.minimum(a, b) * np.int64(n_vertices) + np.maximum(a, b)
    uniq, inverse = np.unique(key.ravel(), return_inverse=True)
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1)
    return edges, inverse.reshape(faces.shape)


def n_dofs(n_vertices: int, n_edges: int, n_faces: int, order: int) -> int:
    """Number of global Lagrange nodes of a P``order`` discretisation."""
    order = _check_order(order)
    return n_vertices + (order - 1) * n_edges + (n_faces if order == 3 else 0)


def _local_to_global(faces: np.ndarray, n_vertices: int, order: int) -> tuple[np.ndarray, int]:
    """Global node index of every local node, shape (m, nloc), and the number of nodes."""
    p = order
    if p == 1:
        return faces, n_vertices
    edges, face_edges = mesh_edges(faces, n_vertices)
    m = faces.shape[0]
    cols = [faces]
    for side, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        base = n_vertices + (p - 1) * face_edges[:, side]
        forward = faces[:, a] < faces[:, b]  # local walk a→b goes from lo to hi
        for k in range(1, p):
            # k-th node from local vertex a is the (k-1)-th from lo, or (p-1-k)-th if reversed
            cols.append((base + np.where(forward, k - 1, p - 1 - k))[:, None])
    n_total = n_vertices + (p - 1) * edges.shape[0]
    if p == 3:
        cols.append((n_total + np.arange(m))[:, None])
        n_total += m
    return np.concatenate(cols, axis=1), n_total


def lagrange_nodes(vertices, faces, order: int = 3) -> np.ndarray:
    """Positions of the global Lagrange nodes, in the numbering of :func:`fem_matrices`.

    Parameters
    ----------
    vertices : array_like, float, shape (n, d)
    faces : array_like, int, shape (m, 3)
    order : {1, 2, 3}

    Returns
    -------
    nodes : ndarray, float64, shape (n_dofs, d)
        Vertices, then edge nodes ``lo + s/p (hi - lo)`` for ``s = 1..p-1``, then (P3) the
        face centroids; units of ``vertices``.
    """
    order = _check_order(order)
    v, f = validate_mesh(vertices, faces, source="lagrange_nodes")
    parts = [v]
    if order > 1:
        edges, _ = mesh_edges(f, v.shape[0])
        lo, hi = v[edges[:, 0]], v[edges[:, 1]]
        t = np.arange(1, order) / order  # (p-1,)
        parts.append(
            (lo[:, None, :] + t[None, :, None] * (hi - lo)[:, None, :]).reshape(-1, v.shape[1])
        )
    if order == 3:
        parts.append(v[f].mean(axis=1))
    return np.concatenate(parts, axis=0)


def fem_matrices(vertices, faces, order: int = 3) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Stiffness and consistent mass matrices of Lagrange P1/P2/P3 elements.

    Parameters
    ----------
    vertices : array_like, float, shape (n, d), d ∈ {2, 3}
        Vertex coordinates (any length unit L).
    faces : array_like, int, shape (m, 3)
        Triangles; orientation does not matter.
    order : {1, 2, 3}
        Polynomial degree of the elements.

    Returns
    -------
    K : scipy.sparse.csr_matrix, float64, shape (n_dofs, n_dofs)
        Stiffness matrix ``∫ ∇φ_i · ∇φ_j dA`` (dimensionless), symmetric positive
        semi-definite with the constants in its kernel.
    M : scipy.sparse.csr_matrix, float64, shape (n_dofs, n_dofs)
        Consistent mass matrix ``∫ φ_i φ_j dA`` (units L²), symmetric positive definite
        (every node lies in a face of positive area, which is checked); ``1ᵀ M 1`` is the
        total area.

    Raises
    ------
    ValueError
        On invalid meshes (:func:`spec2shape.geometry.checks.validate_mesh`: shapes, NaN/inf,
        coordinates that over- or underflow, indices, degenerate faces) and on vertices used
        by no face (their rows of K and M would be zero, so M would be singular).

    Notes
    -----
    ``n_dofs = n + (order - 1) n_edges + [order == 3] m``; see the module docstring for the
    node numbering. Boundary edges get natural (Neumann) conditions: no rows are removed.
    Topology is not checked here: the matrices are assembled for any set of valid triangles
    (also a non-manifold one, whose sheets they couple); :func:`spec2shape.spectral.
    mesh_spectrum` refuses non-manifold meshes and several components before solving.
    """
    order = _check_order(order)
    v, f = validate_mesh(vertices, faces, source="fem_matrices")
    unused = np.setdiff1d(np.arange(v.shape[0]), f.ravel())
    if unused.size:
        raise InputError(
            f"fem_matrices: {unused.size} vertices are used by no face, indices "
            f"{unused[:10].tolist()}{' ...' if unused.size > 10 else ''}; their rows of K and M "
            "would be zero (M singular). Remove them (geometry.io.clean_mesh)."
        )
    mass_ref, s_xx, s_xy, s_yy = reference_matrices(order)
    s_mixed = s_xy + s_xy.T

    e1 = v[f[:, 1]] - v[f[:, 0]]
    e2 = v[f[:, 2]] - v[f[:, 0]]
    g11 = np.einsum("ij,ij->i", e1, e1)
    g12 = np.einsum("ij,ij->i", e1, e2)
    g22 = np.einsum("ij,ij->i", e2, e2)
    det = g11 * g22 - g12 * g12
    sqrt_det = np.sqrt(det)
    # √det g · g⁻¹ = (1/√det g) [[g22, -g12], [-g12, g11]]
    w11, w12, w22 = g22 / sqrt_det, -g12 / sqrt_det, g11 / sqrt_det
    k_loc = w11[:, None, None] * s_xx + w12[:, None, None] * s_mixed + w22[:, None, None] * s_yy
    m_loc = sqrt_det[:, None, None] * mass_ref

    dofs, n_total = _local_to_global(f, v.shape[0], order)
    nloc = dofs.shape[1]
    rows = np.broadcast_to(dofs[:, :, None], (f.shape[0], nloc, nloc)).ravel()
    cols = np.broadcast_to(dofs[:, None, :], (f.shape[0], nloc, nloc)).ravel()
    shape = (n_total, n_total)
    K = sp.coo_matrix((k_loc.ravel(), (rows, cols)), shape=shape).tocsr()
    M = sp.coo_matrix((m_loc.ravel(), (rows, cols)), shape=shape).tocsr()
    return K, M
