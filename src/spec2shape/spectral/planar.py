"""Spectra of 2D shapes given by a closed boundary polygon.

- :func:`planar_spectrum`: Neumann or Dirichlet Laplacian eigenvalues of the planar *domain*
  bounded by a simple polygon — constrained quality Delaunay triangulation of the interior
  (Shewchuk's Triangle, via the ``triangle`` package), then Lagrange P1/P2/P3 FEM
  (:func:`spec2shape.spectral.fem.fem_matrices`).
- :func:`contour_spectrum`: Laplacian eigenvalues of the closed *curve* itself, a 1D
  Riemannian manifold: 1D Lagrange FEM on the arc-length parametrised polyline.
"""

from __future__ import annotations

import logging
from math import prod

import numpy as np
import scipy.sparse as sp
from numpy.polynomial import Polynomial

from spec2shape.spectral.boundary import check_boundary, pencil_eigenpairs
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import fem_matrices

__all__ = ["planar_spectrum", "contour_spectrum", "triangulate_polygon", "polygon_area"]

logger = logging.getLogger(__name__)

# Default mesh density: max_area = polygon area / DEFAULT_TRIANGLES. With the minimum angle
# of 30° Triangle then produces roughly 1.5-2x this many triangles; 2000 keeps a P3 problem
# near 10^4 unknowns (well under a second) while resolving the first 30 modes of a convex
# shape to ~1e-7 (see tests/test_planar.py).
DEFAULT_TRIANGLES = 2000
# Triangle's Delaunay refinement is guaranteed to terminate for minimum angles up to ~34°.
MAX_MIN_ANGLE = 34.0
# Pairs of segments tested per vectorised block of the self-intersection check (memory bound).
_PAIR_BLOCK = 2_000_000


def _validate_polygon(boundary_xy, where: str, dim_any: bool = False) -> np.ndarray:
    """Return the boundary as float64 (n, d) or raise ``ValueError`` naming the problem.

    Checks shape (d == 2 unless ``dim_any``), finiteness, n >= 3, that the closing vertex is
    not repeated and that no segment has zero length.
    """
    xy = np.asarray(boundary_xy)
    if xy.ndim != 2 or (xy.shape[1] != 2 if not dim_any else xy.shape[1] < 2):
        want = "(n, d) with d >= 2" if dim_any else "(n, 2)"
        raise ValueError(f"{where}: boundary_xy must be an {want} array, got shape {xy.shape}")
    if not np.issubdtype(xy.dtype, np.number) or np.iscomplexobj(xy):
        raise ValueError(f"{where}: boundary_xy must be real numbers, got dtype {xy.dtype}")
    xy = xy.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(xy).all(axis=1))
    if bad.size:
        raise ValueError(f"{where}: boundary_xy has NaN/inf at rows {bad[:10].tolist()}")
    n = xy.shape[0]
    if n < 3:
        raise ValueError(f"{where}: a closed polygon needs at least 3 vertices, got {n}")
    if np.array_equal(xy[0], xy[-1]):
        raise ValueError(
            f"{where}: the last vertex repeats the first; the polygon is closed implicitly, "
            f"pass boundary_xy[:-1]"
        )
    seg_len = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)
    zero = np.flatnonzero(seg_len == 0)
    if zero.size:
        raise ValueError(
            f"{where}: zero-length boundary segments after vertices {zero[:10].tolist()} "
            f"(consecutive duplicate vertices); remove the duplicates"
        )
    return xy


def polygon_area(boundary_xy) -> float:
    """Signed area of a closed polygon (shoelace formula).

    Parameters
    ----------
    boundary_xy : array_like, float, shape (n, 2)
        Vertices in order, the first not repeated at the end.

    Returns
    -------
    float
        Area in squared input units; positive for counter-clockwise order.
    """
    xy = np.asarray(boundary_xy, dtype=np.float64)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles (a, b, c); arrays broadcast over leading axes."""
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )


def _in_box(u: np.ndarray, v: np.ndarray, w: np.ndarray, tol: float) -> np.ndarray:
    """Whether points w (m, 2) lie in the bounding boxes of segments (u, v), widened by tol."""
    lo, hi = np.minimum(u, v) - tol, np.maximum(u, v) + tol
    return ((w >= lo) & (w <= hi)).all(axis=1)


def _check_simple(xy: np.ndarray, where: str) -> None:
    """Raise ``ValueError`` unless the closed polygon ``xy`` (n, 2) is simple.

    Two non-adjacent segments intersect iff each one's endpoints lie on opposite sides of (or
    on) the other's line, with collinear touching resolved by a bounding-box test; adjacent
    segments only meet at their shared vertex unless the polygon folds back on itself there
    (zero interior angle). Orientation tests use a tolerance of 1e-12 × diameter².
    """
    n = xy.shape[0]
    # Duplicate vertices (non-consecutive) make the polygon touch itself.
    _, first, counts = np.unique(xy, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = np.flatnonzero((xy[:, None, :] == xy[first[counts > 1]][None]).all(-1).any(1))
        raise ValueError(
            f"{where}: the polygon is not simple, vertices {dup[:10].tolist()} coincide; "
            f"remove the duplicates"
        )
    scale = float(np.ptp(xy, axis=0).max())
    eps = 1e-12 * scale * scale
    nxt = np.roll(xy, -1, axis=0)
    prv = np.roll(xy, 1, axis=0)
    fold = (np.abs(_orient(prv, xy, nxt)) <= eps) & (np.sum((prv - xy) * (nxt - xy), axis=1) > 0)
    if fold.any():
        idx = np.flatnonzero(fold)
        raise ValueError(
            f"{where}: the polygon folds back on itself (zero angle) at vertices "
            f"{idx[:10].tolist()}; it is not simple"
        )
    if n < 4:
        return
    tol = 1e-12 * scale
    for ai, bi in _overlapping_segment_pairs(xy, nxt, tol):
        p, q, r, s = xy[ai], nxt[ai], xy[bi], nxt[bi]
        o1, o2 = _orient(p, q, r), _orient(p, q, s)
        o3, o4 = _orient(r, s, p), _orient(r, s, q)
        z1, z2, z3, z4 = (np.abs(o) <= eps for o in (o1, o2, o3, o4))
        proper = (o1 * o2 < 0) & (o3 * o4 < 0) & ~(z1 | z2 | z3 | z4)
        # A point on the other segment's line touches it iff it is in its bounding box.
        touch = (
            (z1 & _in_box(p, q, r, tol))
            | (z2 & _in_box(p, q, s, tol))
            | (z3 & _in_box(r, s, p, tol))
            | (z4 & _in_box(r, s, q, tol))
        )
        hit = np.flatnonzero(proper | touch)
        if hit.size:
            pairs = sorted((int(min(ai[h], bi[h])), int(max(ai[h], bi[h]))) for h in hit[:5])
            raise ValueError(
                f"{where}: the polygon self-intersects: segments (i, i+1) and (j, j+1) cross "
                f"for (i, j) in {pairs}{' ...' if hit.size > 5 else ''}; pass a simple closed "
                f"polygon"
            )


def _overlapping_segment_pairs(xy: np.ndarray, nxt: np.ndarray, tol: float):
    """Blocks ``(a, b)`` of non-adjacent segment pairs whose bounding boxes overlap.

    Sort and sweep: with segments sorted by their smallest x, segment a's x-interval overlaps
    those of the later segments b whose smallest x is at most a's largest x, a contiguous
    run found by binary search. The work is proportional to the number of x-overlapping
    pairs (O(n) for usual contours) instead of n². Blocks hold about ``_PAIR_BLOCK`` pairs.
    """
    n = xy.shape[0]
    lo, hi = np.minimum(xy, nxt), np.maximum(xy, nxt)
    order = np.argsort(lo[:, 0], kind="stable")
    xs = lo[order, 0]
    end = np.searchsorted(xs, hi[order, 0] + tol, side="right")  # exclusive, sorted positions
    count = np.maximum(end - np.arange(1, n + 1), 0)
    cum = np.concatenate([[0], np.cumsum(count)])
    start = 0
    while start < n:
        stop = max(start + 1, int(np.searchsorted(cum, cum[start] + _PAIR_BLOCK, side="right")) - 1)
        stop = min(stop, n)
        c = count[start:stop]
        a_pos = np.repeat(np.arange(start, stop), c)
        # Offsets 1..c within each run: global index minus the run's first index.
        b_pos = a_pos + 1 + np.arange(a_pos.size) - np.repeat(cum[start:stop] - cum[start], c)
        a, b = order[a_pos], order[b_pos]
        diff = np.abs(a - b)
        keep = (diff != 1) & (diff != n - 1)
        keep &= (lo[a, 1] <= hi[b, 1] + tol) & (lo[b, 1] <= hi[a, 1] + tol)
        yield a[keep], b[keep]
        start = stop


def triangulate_polygon(
    boundary_xy,
    max_area: float | None = None,
    *,
    min_angle: float = 30.0,
    boundary_steiner: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Quality constrained Delaunay triangulation of the interior of a simple polygon.

    Parameters
    ----------
    boundary_xy : array_like, float, shape (n, 2)
        Simple closed polygon, either orientation, the first vertex not repeated.
    max_area : float, optional
        Largest triangle area (squared input units). Default: polygon area /
        ``DEFAULT_TRIANGLES`` (2000).
    min_angle : float
        Minimum triangle angle in degrees (Triangle's ``q`` switch), in (0, 34].
    boundary_steiner : bool
        If False, Triangle may not split boundary segments (``Y`` switch): the mesh boundary
        is exactly the input polygon, at the price of poor triangles along long segments.

    Returns
    -------
    vertices : ndarray, float64, shape (n_vertices, 2)
        Mesh vertices; the first ``n`` are ``boundary_xy`` in input order, then boundary
        Steiner points (if allowed) and interior points.
    faces : ndarray, int64, shape (n_faces, 3)
        Triangles, counter-clockwise.

    Raises
    ------
    ValueError
        If the polygon is malformed or not simple, or the parameters are out of range.
    """
    where = "triangulate_polygon"
    xy = _validate_polygon(boundary_xy, where)
    _check_simple(xy, where)
    area = abs(polygon_area(xy))
    if max_area is None:
        max_area = area / DEFAULT_TRIANGLES
    if not (np.isfinite(max_area) and max_area > 0):
        raise ValueError(f"{where}: max_area must be a positive number, got {max_area!r}")
    if not 0 < min_angle <= MAX_MIN_ANGLE:
        raise ValueError(
            f"{where}: min_angle must be in (0, {MAX_MIN_ANGLE}] degrees (Triangle's "
            f"refinement may not terminate above), got {min_angle!r}"
        )
    import triangle

    n = xy.shape[0]
    segments = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
    # Triangle's switch parser reads digits and '.' only: scientific notation would be
    # silently ignored, so the numbers are written positionally.
    flags = (
        f"pq{np.format_float_positional(min_angle, trim='-')}"
        f"a{np.format_float_positional(max_area, trim='-')}" + ("" if boundary_steiner else "Y")
    )
    out = triangle.triangulate({"vertices": xy, "segments": segments}, flags)
    vertices = np.asarray(out["vertices"], dtype=np.float64)
    faces = np.asarray(out["triangles"], dtype=np.int64)
    # Triangle numbers the input vertices first and in order; boundary correspondence relies
    # on it, so verify rather than assume.
    if vertices.shape[0] < n or not np.array_equal(vertices[:n], xy):
        raise RuntimeError(f"{where}: Triangle did not keep the boundary vertices first")
    mesh_area = 0.5 * np.abs(_orient(*(vertices[faces[:, j]] for j in range(3)))).sum()
    if not np.isclose(mesh_area, area, rtol=1e-9):
        raise RuntimeError(
            f"{where}: triangulation area {mesh_area:.12g} differs from polygon area {area:.12g}"
        )
    logger.debug(
        "triangulate_polygon: %d boundary, %d vertices, %d faces (flags %s)",
        n,
        vertices.shape[0],
        faces.shape[0],
        flags,
    )
    return vertices, faces


def planar_spectrum(
    boundary_xy,
    k: int = 30,
    order: int = 3,
    max_area: float | None = None,
    normalize: str = "none",
    *,
    min_angle: float = 30.0,
    boundary_steiner: bool = True,
    return_mesh: bool = False,
    boundary: str = "neumann",
):
    """Laplacian eigenvalues of the planar domain bounded by a simple polygon.

    ``boundary="neumann"`` (``∂u/∂n = 0``, the "free membrane") excludes the constant mode
    ``λ0 = 0``; ``"dirichlet"`` (``u = 0``, the clamped drum of "can one hear the shape of a
    drum") has ``λ1 > 0`` first (:mod:`spec2shape.spectral.boundary`). The polygon's
    straight sides bound the accuracy on curved domains: a disk as an N-gon is off by about
    the polygon's relative area deficit, ``1 - (N/2π) sin(2π/N) ≈ (2π²/3) / N²``.

    Parameters
    ----------
    boundary_xy : array_like, float, shape (n, 2)
        Simple closed polygon (either orientation, the first vertex not repeated).
    k : int
        Number of eigenvalues (Neumann: the constant mode λ0 = 0 is dropped).
    order : {1, 2, 3}
        Lagrange element degree.
    max_area : float, optional
        Largest triangle area; default polygon area / 2000 (see :func:`triangulate_polygon`).
    normalize : {"none", "area"}
        ``"area"`` multiplies by the polygon area (scale invariant).
    min_angle, boundary_steiner
        Passed to :func:`triangulate_polygon`.
    return_mesh : bool
        Also return the triangulation.
    boundary : {"neumann", "dirichlet"}
        Boundary condition on the polygon.

    Returns
    -------
    evals : ndarray, float64, shape (k,)
        λ1 ≤ … ≤ λk (inverse squared input units, dimensionless with ``"area"``).
    vertices : ndarray, float64, shape (n_vertices, 2)
        Only with ``return_mesh``; the first ``n`` rows are ``boundary_xy``.
    faces : ndarray, int64, shape (n_faces, 3)
        Only with ``return_mesh``.

    Raises
    ------
    ValueError
        On a malformed or self-intersecting polygon, bad ``k`` / ``normalize`` /
        ``boundary``, or a mesh too coarse for ``k`` (pass a smaller ``max_area``).
    """
    where = "planar_spectrum"
    _check_k(k, where)
    check_boundary(boundary, where)
    if normalize not in ("none", "area"):
        raise ValueError(f"{where}: normalize must be 'none' or 'area', got {normalize!r}")
    vertices, faces = triangulate_polygon(
        boundary_xy, max_area, min_angle=min_angle, boundary_steiner=boundary_steiner
    )
    K, M = fem_matrices(vertices, faces, order=order)
    evals, _ = pencil_eigenpairs(K, M, k, faces, vertices.shape[0], order, boundary, where=where)
    if normalize == "area":
        evals = evals * abs(polygon_area(np.asarray(boundary_xy, dtype=np.float64)))
    if return_mesh:
        return evals, vertices, faces
    return evals


def _check_k(k, where: str) -> None:
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise ValueError(f"{where}: k must be a positive integer, got {k!r}")


def _reference_matrices_1d(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness ∫φa'φb' and mass ∫φaφb of degree-``order`` Lagrange elements on [0, 1].

    Nodes ξ_a = a / order, a = 0..order (local order: left vertex, interior nodes, right
    vertex). The products are polynomials, integrated exactly by antiderivatives.
    """
    xi = np.arange(order + 1) / order
    basis = [
        Polynomial.fromroots(np.delete(xi, a))
        / prod(xi[a] - xi[b] for b in range(order + 1) if b != a)
        for a in range(order + 1)
    ]
    deriv = [phi.deriv() for phi in basis]

    def integral(poly: Polynomial) -> float:
        anti = poly.integ()
        return float(anti(1.0) - anti(0.0))

    S = np.array([[integral(da * db) for db in deriv] for da in deriv])
    Mref = np.array([[integral(pa * pb) for pb in basis] for pa in basis])
    return S, Mref


def contour_spectrum(boundary_xy, k: int = 30, order: int = 3, normalize: str = "none"):
    """Laplacian eigenvalues of a closed polygonal curve (1D FEM in arc length).

    The curve is a 1D Riemannian manifold: its Laplacian -d²/ds² depends only on arc length,
    so a closed polyline of length L is intrinsically a circle of length L with exact
    eigenvalues (2πm/L)², m = 1, 2, … (each twice). The FEM uses one element per segment,
    the element of length h with matrices S_ref / h and h M_ref (exact reference integrals);
    unknowns: the n vertex nodes first (input order), then ``order - 1`` interior nodes per
    segment. Self-intersections do not matter intrinsically and are not checked.

    Parameters
    ----------
    boundary_xy : array_like, float, shape (n, d), d >= 2
        Vertices of the closed curve in order, the first not repeated.
    k : int
        Number of eigenvalues (λ0 = 0 dropped); needs n·order >= k + 2 unknowns.
    order : {1, 2, 3}
        Degree of the 1D Lagrange elements.
    normalize : {"none", "length"}
        ``"length"`` multiplies by L² (scale invariant).

    Returns
    -------
    evals : ndarray, float64, shape (k,)
        λ1 ≤ … ≤ λk in inverse squared input units (dimensionless with ``"length"``).

    Raises
    ------
    ValueError
        On malformed input, zero-length segments, bad ``order``/``normalize`` or too few
        unknowns for ``k``.
    """
    where = "contour_spectrum"
    xy = _validate_polygon(boundary_xy, where, dim_any=True)
    _check_k(k, where)
    if order not in (1, 2, 3):
        raise ValueError(f"{where}: order must be 1, 2 or 3, got {order!r}")
    if normalize not in ("none", "length"):
        raise ValueError(f"{where}: normalize must be 'none' or 'length', got {normalize!r}")
    n = xy.shape[0]
    n_dofs = n * order
    if n_dofs < k + 2:
        raise ValueError(
            f"{where}: {n} segments with order {order} give {n_dofs} unknowns, too few for "
            f"k={k}; pass a finer polyline or a smaller k"
        )
    h = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)  # (n,) segment lengths
    S, Mref = _reference_matrices_1d(order)
    e = np.arange(n)
    interior = n + e[:, None] * (order - 1) + np.arange(order - 1)[None, :]
    dofs = np.column_stack([e, interior, (e + 1) % n])  # (n, order + 1)
    rows = np.repeat(dofs, order + 1, axis=1).ravel()
    cols = np.tile(dofs, (1, order + 1)).ravel()
    Kv = (S[None] / h[:, None, None]).ravel()
    Mv = (Mref[None] * h[:, None, None]).ravel()
    K = sp.csr_matrix((Kv, (rows, cols)), shape=(n_dofs, n_dofs))
    M = sp.csr_matrix((Mv, (rows, cols)), shape=(n_dofs, n_dofs))
    # Natural boundary conditions / a closed curve: K's null space is the constants.
    evals, _ = smallest_eigenpairs(K, M, k, nullspace=np.ones(K.shape[0]))
    if normalize == "length":
        evals = evals * float(h.sum()) ** 2
    return evals
