"""Laplace–Beltrami spectra of point clouds sampled from a 2-manifold in R^d.

Two discretisations, both baselines for the point-cloud spectrum experiment:

``"belkin"``
    Belkin, Sun & Wang (2009), "Constructing Laplace operator from point clouds in R^d":
    a heat-kernel operator whose integral over the surface is approximated with per-point
    area weights estimated from local tangent-plane triangulations (:func:`belkin_laplacian`).
``"local_triangulation"``
    Sharp & Crane (2020), ``robust_laplacian.point_cloud_laplacian``: an intrinsic Delaunay
    Laplacian of local tangent-plane triangulations (cotangent stiffness, lumped mass), the
    modern stand-in for the local-triangulation operator of Clarenz et al. (2004).

Both produce a symmetric positive semidefinite stiffness ``K`` and a diagonal, positive mass
``M``; the spectrum is that of the generalised problem ``K φ = λ M φ``, solved by
shift-invert Lanczos (:func:`spec2shape.spectral.eigs.smallest_eigenpairs`).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay, QhullError, cKDTree

from spec2shape.errors import InputError
from spec2shape.spectral.eigs import smallest_eigenpairs

__all__ = ["point_cloud_spectrum", "belkin_laplacian", "tangent_plane_areas"]

logger = logging.getLogger(__name__)

METHODS = ("belkin", "local_triangulation")
NORMALIZATIONS = ("none", "area")

# Defaults of the Belkin operator (see belkin_laplacian for the meaning of each). The heat
# kernel width is t = T_FACTOR * h^2 with h^2 = mean area per point. A wide kernel biases the
# eigenvalues low, roughly by t λ / 2 (on the unit sphere the continuum operator's eigenvalues,
# exact by Funk–Hecke, are 0.8 / 2.1 / 3.7 / 5.7 % low for l = 2..5 at t = 4π/3000); a narrow
# one is undersampled and noisy. On 3000 points of the unit sphere
# (relative error of λ1..λ15, i.e. l = 1..3) T_FACTOR = 0.25 / 0.5 / 1 / 2 / 4 gave
# 1.3 / 1.5 / 2.5 / 4.5 / 8.4 % on Fibonacci points and 37 / 14 / 6.7 / 6.6 / 9.9 % on
# uniformly random points: 1 is the robust choice.
BELKIN_T_FACTOR = 1.0
# Gaussian truncated at CUTOFF standard deviations (sigma = sqrt(2 t)). In 2D the share of the
# kernel's second moment (which is what produces the Laplacian) lying beyond a*sigma is
# (1 + a^2/2) exp(-a^2/2): 0.3% at a = 4, 4.5e-4 at a = 4.5.
BELKIN_CUTOFF = 4.5
# Neighbours (besides the point itself) of the local tangent-plane triangulation. Random
# samples need many: with 6 / 10 / 15 / 25 neighbours the areas of 3000 uniformly random
# sphere points summed to 44 / 74 / 91 / 99.2 % of 4π (the centre falls on the hull of too
# small a neighbourhood and loses part of its star); Fibonacci points reach 99.9 % at 10.
BELKIN_AREA_NEIGHBORS = 25


def _validate_points(points, k: int) -> np.ndarray:
    """Return ``points`` as float64 (n, d), d >= 2, or raise ``ValueError``."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 2:
        raise InputError(
            f"point_cloud_spectrum: points must be an (n, d) array with d >= 2 coordinates, "
            f"got shape {p.shape}; pass one point per row"
        )
    if not np.issubdtype(p.dtype, np.number) or np.iscomplexobj(p):
        raise InputError(f"point_cloud_spectrum: points must be real numbers, got {p.dtype}")
    p = p.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
    if bad.size:
        raise InputError(
            f"point_cloud_spectrum: points contain NaN/inf at rows {bad[:10].tolist()}"
            f"{' ...' if bad.size > 10 else ''} ({bad.size} rows); remove or repair them"
        )
    _, first, counts = np.unique(p, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        raise InputError(
            f"point_cloud_spectrum: {int((counts - 1).sum())} duplicate points (e.g. copies of "
            f"row {int(first[counts > 1][0])}); remove duplicates, e.g. np.unique(points, axis=0)"
        )
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise InputError(f"point_cloud_spectrum: k must be a positive integer, got {k!r}")
    if p.shape[0] < k + 2:
        raise InputError(
            f"point_cloud_spectrum: {p.shape[0]} points cannot give k={k} non-constant "
            f"eigenvalues; need at least k + 2 = {k + 2} points (use more points or a smaller k)"
        )
    return p


def tangent_plane_areas(points, n_neighbors: int = BELKIN_AREA_NEIGHBORS) -> np.ndarray:
    """Area weight of each point from a triangulation of its projected neighbourhood.

    For each point ``p``: its ``n_neighbors`` nearest neighbours and ``p`` itself are
    projected onto the PCA tangent plane of that neighbourhood (the two leading principal
    directions), triangulated by a 2D Delaunay triangulation, and ``p`` receives one third
    of the area of the triangles incident to it — the barycentric dual area of ``p`` in its
    own local mesh (Belkin, Sun & Wang 2009, Sec. 4).

    Parameters
    ----------
    points : array_like, float, shape (n, d)
        Samples of a 2-manifold in R^d, d >= 2.
    n_neighbors : int
        Neighbours used for the tangent plane and the local triangulation (>= 3).

    Returns
    -------
    areas : ndarray, float64, shape (n,)
        Area weights, in squared input units; their sum estimates the surface area.

    Raises
    ------
    ValueError
        If ``n_neighbors`` is too small or too large for the cloud, or if a point gets no
        area (its neighbourhood is degenerate, e.g. duplicate or collinear points).
    """
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    if not 3 <= n_neighbors <= n - 1:
        raise InputError(
            f"tangent_plane_areas: n_neighbors must be in [3, n_points - 1 = {n - 1}], "
            f"got {n_neighbors}"
        )
    _, idx = cKDTree(p).query(p, k=n_neighbors + 1)
    # Row 0 of each neighbourhood is the point itself (distance 0), unless duplicates tie;
    # force it so that local vertex 0 is always the centre.
    idx[:, 0] = np.arange(n)
    local = p[idx] - p[:, None, :]  # (n, m+1, d), centre at the origin
    centred = local - local.mean(axis=1, keepdims=True)
    # Right singular vectors = principal directions; the two leading ones span the plane.
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    plane = np.einsum("nmd,ncd->nmc", local, vt[:, :2, :])  # (n, m+1, 2)
    areas = np.zeros(n)
    for i in range(n):
        try:
            tri = Delaunay(plane[i]).simplices
        except QhullError:
            continue  # left at zero area and reported below
        star = tri[(tri == 0).any(axis=1)]
        e1 = plane[i][star[:, 1]] - plane[i][star[:, 0]]
        e2 = plane[i][star[:, 2]] - plane[i][star[:, 0]]
        cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # twice the signed triangle areas
        areas[i] = np.abs(cross).sum() / 6.0  # sum of triangle areas / 3
    bad = np.flatnonzero(~(areas > 0))
    if bad.size:
        raise InputError(
            f"tangent_plane_areas: {bad.size} points get no area from their local "
            f"triangulation (degenerate neighbourhood: duplicate or collinear points), "
            f"e.g. rows {bad[:10].tolist()}; remove duplicate points or increase n_neighbors"
        )
    return areas


def belkin_laplacian(
    points,
    *,
    t: float | None = None,
    t_factor: float = BELKIN_T_FACTOR,
    cutoff: float = BELKIN_CUTOFF,
    n_neighbors: int = BELKIN_AREA_NEIGHBORS,
) -> tuple[sp.csr_matrix, sp.csr_matrix, float]:
    """Symmetric form of the Belkin–Sun–Wang point-cloud Laplace operator.

    The operator of the paper, for a 2-manifold sampled by points ``p_j`` with area weights
    ``a_j`` (:func:`tangent_plane_areas`), is

        (L f)_i = 1/(4 π t²) Σ_j exp(-|p_i - p_j|² / (4t)) a_j (f_j - f_i),

    a quadrature of the heat-kernel operator that converges to Δf (the non-positive
    Laplace–Beltrami operator) as t → 0 and the sampling densifies. ``L`` is not symmetric
    (the weight ``a_j`` sits on one side). Multiplying row ``i`` by ``a_i`` symmetrises it:
    with ``W_ij = a_i a_j exp(-|p_i - p_j|²/(4t)) / (4 π t²)`` (= ``W_ji`` ≥ 0),

        a_i (L f)_i = Σ_j W_ij (f_j - f_i) = -(K f)_i,   K = diag(W 1) - W,

    so ``-L φ = λ φ`` is exactly ``K φ = λ A φ`` with ``A = diag(a)``: the same eigenvalues,
    now a symmetric-definite pencil. ``K`` is a weighted graph Laplacian,
    ``fᵀ K f = ½ Σ_ij W_ij (f_i - f_j)² ≥ 0``, positive semidefinite with the constants as
    null space when the kernel graph is connected; ``A`` is diagonal and positive.

    Kernel width: ``t = t_factor * h²`` with ``h² = mean(a)`` the mean area per point (the
    squared sampling spacing; a hexagonal sampling of spacing ``s`` has ``h² = (√3/2) s²``),
    unless ``t`` is given. The Gaussian is truncated at ``|p_i - p_j| < cutoff *
    sqrt(2t)`` (``sqrt(2t)`` is its standard deviation).

    Parameters
    ----------
    points : array_like, float, shape (n, d)
        Samples of a 2-manifold in R^d, d >= 2 (input units).
    t : float, optional
        Heat-kernel width in squared input units; overrides ``t_factor``.
    t_factor : float
        ``t / h²`` when ``t`` is not given.
    cutoff : float
        Neighbourhood radius in kernel standard deviations.
    n_neighbors : int
        Neighbours of the local triangulation used for the area weights.

    Returns
    -------
    K : scipy.sparse.csr_matrix, float64, shape (n, n)
        Symmetric positive semidefinite stiffness (units: 1, i.e. area × length⁻²).
    M : scipy.sparse.csr_matrix, float64, shape (n, n)
        Diagonal mass ``diag(a)`` (squared input units).
    t : float
        The kernel width used.

    Raises
    ------
    ValueError
        On non-positive ``t``/``t_factor``/``cutoff``, or if the truncated kernel graph is
        disconnected (more than one component: the spectrum would have several zero modes).
    """
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    if not cutoff > 0:
        raise InputError(f"belkin_laplacian: cutoff must be > 0, got {cutoff!r}")
    tree = cKDTree(p)
    if t is None:
        if not t_factor > 0:
            raise InputError(f"belkin_laplacian: t_factor must be > 0, got {t_factor!r}")
    elif not t > 0:
        raise InputError(f"belkin_laplacian: t must be > 0, got {t!r}")
    areas = tangent_plane_areas(p, n_neighbors)
    if t is None:
        # h² = mean area per point: the squared sampling spacing, independent of how the
        # points are arranged (nearest-neighbour distances of random samples are about half
        # those of a regular sampling of the same density).
        t = t_factor * float(areas.mean())
    t = float(t)

    radius = cutoff * np.sqrt(2.0 * t)
    pairs = tree.query_pairs(radius, output_type="ndarray")  # (m, 2), i < j
    i, j = pairs[:, 0], pairs[:, 1]
    d2 = np.sum((p[i] - p[j]) ** 2, axis=1)
    w = areas[i] * areas[j] * np.exp(-d2 / (4.0 * t)) / (4.0 * np.pi * t * t)
    W = sp.coo_matrix(
        (np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n)
    ).tocsr()
    n_comp, _ = connected_components(W, directed=False)
    if n_comp > 1:
        raise InputError(
            f"belkin_laplacian: the heat-kernel graph (radius {radius:.4g}) has {n_comp} "
            f"connected components; the cloud is split or t is too small — pass one component "
            f"or a larger t / t_factor / cutoff"
        )
    K = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    M = sp.diags(areas).tocsr()
    logger.debug("belkin_laplacian: n=%d t=%.4g radius=%.4g nnz/row=%.1f", n, t, radius, W.nnz / n)
    return K, M, t


# A neighbourhood whose second principal extent is below this fraction of its first is a
# line to working precision: robust_laplacian cannot triangulate it (it then fails inside
# geometry-central with "GC_SAFETY_ASSERT FAILURE ... unreferenced vertex").
COLLINEAR_RTOL = 1e-6


def _check_local_triangulation_input(p: np.ndarray, n_neighbors) -> None:
    """Refuse what robust_laplacian's tangent-plane triangulations cannot handle.

    ``n_neighbors`` must lie in ``[3, n - 1]``, and the ``n_neighbors`` nearest neighbours of
    every point must span a plane (not be collinear): the two leading principal extents of
    each neighbourhood are compared. Raises ``ValueError`` naming the offending rows.
    """
    n = p.shape[0]
    if isinstance(n_neighbors, bool) or not isinstance(n_neighbors, int | np.integer):
        raise InputError(
            f"point_cloud_spectrum: n_neighbors must be an integer, got {n_neighbors!r}"
        )
    if not 3 <= n_neighbors <= n - 1:
        raise InputError(
            f"point_cloud_spectrum: method='local_triangulation' needs n_neighbors in [3, n - 1 "
            f"= {n - 1}] for {n} points, got {n_neighbors}; pass a smaller n_neighbors or more "
            "points"
        )
    _, idx = cKDTree(p).query(p, k=n_neighbors + 1)
    local = p[idx] - p[idx].mean(axis=1, keepdims=True)  # (n, n_neighbors + 1, d)
    var = np.linalg.eigvalsh(np.einsum("nkd,nke->nde", local, local))  # ascending
    collinear = np.flatnonzero(var[:, -2] <= COLLINEAR_RTOL**2 * var[:, -1])
    if collinear.size:
        raise InputError(
            f"point_cloud_spectrum: the {n_neighbors} nearest neighbours of {collinear.size} "
            f"points lie on a line (rows {collinear[:10].tolist()}"
            f"{' ...' if collinear.size > 10 else ''}), so no tangent-plane triangulation "
            "exists: the points must sample a surface (not a curve); remove those points or "
            "pass a larger n_neighbors"
        )


def _local_triangulation_laplacian(p: np.ndarray, n_neighbors: int, mollify_factor: float):
    """``robust_laplacian.point_cloud_laplacian`` on (n, 3) points (2D clouds get z = 0)."""
    try:
        import robust_laplacian
    except ImportError as exc:  # optional dependency (extra "baselines")
        raise ImportError(
            "point_cloud_spectrum(method='local_triangulation') needs robust-laplacian: "
            "pip install 'spec2shape[baselines]'"
        ) from exc
    # robust_laplacian is not translation invariant: on 3000 Fibonacci points of the unit
    # sphere its λ1..λ15 error grew from 0.5% (centred) to 7.6% / 9.1% with the sphere moved
    # by (5, 5, 5) / (100, 100, 100). Centring makes the result depend on the shape only.
    p = p - p.mean(axis=0)
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    elif p.shape[1] != 3:
        raise InputError(
            f"point_cloud_spectrum: method='local_triangulation' needs points in R^2 or R^3, "
            f"got d={p.shape[1]}; use method='belkin' for higher dimensions"
        )
    _check_local_triangulation_input(p, n_neighbors)
    try:
        L, M = robust_laplacian.point_cloud_laplacian(
            p, mollify_factor=mollify_factor, n_neighbors=int(n_neighbors)
        )
    except RuntimeError as exc:  # geometry-central's assertions, on inputs not caught above
        raise InputError(
            f"point_cloud_spectrum: robust_laplacian could not triangulate the {len(p)} points "
            f"({str(exc).splitlines()[0]}); check that they sample a surface without "
            "duplicates, or use method='belkin'"
        ) from exc
    return sp.csr_matrix(L, dtype=np.float64), sp.csr_matrix(M, dtype=np.float64)


def point_cloud_spectrum(
    points, k: int = 30, method: str = "belkin", normalize: str = "none", **options
) -> np.ndarray:
    """The k smallest non-zero Laplace–Beltrami eigenvalues of a sampled surface.

    Parameters
    ----------
    points : array_like, float, shape (n, d)
        Samples of a connected 2-manifold (closed or with boundary; Neumann conditions) in
        R^d; ``method="local_triangulation"`` needs d in {2, 3}. n >= k + 2.
    k : int
        Number of eigenvalues returned (the constant mode λ0 ≈ 0 is dropped).
    method : {"belkin", "local_triangulation"}
        Discretisation, see the module docstring.
    normalize : {"none", "area"}
        ``"area"`` multiplies the eigenvalues by the estimated surface area (the sum of the
        mass matrix), making them scale invariant (ShapeDNA).
    **options
        ``method="belkin"``: ``t``, ``t_factor``, ``cutoff``, ``n_neighbors`` of
        :func:`belkin_laplacian` (defaults: t = h², h² the mean area per point; cutoff
        4.5 σ; 25 neighbours for the area weights).
        ``method="local_triangulation"``: ``n_neighbors`` (default 30) and
        ``mollify_factor`` (default 1e-5) of ``robust_laplacian.point_cloud_laplacian``.

    Returns
    -------
    evals : ndarray, float64, shape (k,)
        λ1 ≤ … ≤ λk in inverse squared input units (dimensionless with ``"area"``).

    Raises
    ------
    ValueError
        On malformed points (shape, NaN/inf, too few for k), an unknown method,
        normalisation or option, or a disconnected kernel graph.
    """
    p = _validate_points(points, k)
    if method not in METHODS:
        raise InputError(f"point_cloud_spectrum: method must be one of {METHODS}, got {method!r}")
    if normalize not in NORMALIZATIONS:
        raise InputError(
            f"point_cloud_spectrum: normalize must be one of {NORMALIZATIONS}, got {normalize!r}"
        )
    allowed = (
        {"t", "t_factor", "cutoff", "n_neighbors"}
        if method == "belkin"
        else {"n_neighbors", "mollify_factor"}
    )
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InputError(
            f"point_cloud_spectrum: unknown option(s) {unknown} for method={method!r}; "
            f"allowed: {sorted(allowed)}"
        )
    if method == "belkin":
        K, M, _ = belkin_laplacian(p, **options)
    else:
        K, M = _local_triangulation_laplacian(
            p, options.get("n_neighbors", 30), options.get("mollify_factor", 1e-5)
        )
        n_comp, _ = connected_components(K, directed=False)
        if n_comp > 1:
            raise InputError(
                f"point_cloud_spectrum: the local-triangulation graph has {n_comp} connected "
                f"components; pass one component or a larger n_neighbors"
            )
    # Both Laplacians are graph-like (rows of K sum to zero): the constants are K's null space.
    evals, _ = smallest_eigenpairs(K, M, k, nullspace=np.ones(K.shape[0]))
    if normalize == "area":
        evals = evals * float(M.diagonal().sum())
    return evals
