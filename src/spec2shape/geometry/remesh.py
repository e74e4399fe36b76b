"""Quadric decimation and barycentric transfer onto a decimated template.

The paper evaluates on meshes of 1000 / 500 / 200 vertices. Shapes in correspondence (COMA,
ICT-FaceKit, SMAL) are brought to a lower resolution by decimating *one* template and
carrying every shape across with fixed barycentric coordinates, so the decimated shapes
stay in correspondence with each other:

1. ``v_lo, f_lo = decimate(v_template, faces, 1000)``
2. ``face_idx, bary = barycentric_coordinates(v_template, faces, v_lo)``
3. ``shapes_lo = apply_barycentric(shapes, faces, face_idx, bary)`` (with ``f_lo`` as the
   shared connectivity), or steps 2-3 at once with :func:`barycentric_transfer`.
"""

from __future__ import annotations

import logging

import fast_simplification
import numpy as np
import trimesh

from spec2shape.errors import InputError
from spec2shape.geometry.checks import check_manifold, connected_components, validate_mesh

__all__ = ["decimate", "barycentric_coordinates", "apply_barycentric", "barycentric_transfer"]

log = logging.getLogger(__name__)


def decimate(
    vertices,
    faces,
    target_vertices: int,
    *,
    rel_tol: float = 0.05,
    max_iter: int = 8,
    aggressiveness: float = 7.0,
    preserve_border: bool = False,
    source: str = "mesh",
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric-error edge-collapse decimation to about ``target_vertices`` vertices.

    Uses ``fast_simplification`` (a binding of Sp4cerat's Fast-Quadric-Mesh-Simplification,
    Garland-Heckbert quadrics). That library stops at a *face* count; the face count that
    yields the requested vertex count is found by fixed-point updates: start from the
    input's face/vertex ratio (Euler: F ~ 2V on a closed surface, less on an open one),
    then rescale the face target by ``target / obtained`` until the vertex count is within
    ``rel_tol``. Each try decimates the original mesh, so the result is deterministic.

    Parameters
    ----------
    vertices : array_like, float, shape (n, 3)
    faces : array_like, int, shape (m, 3)
    target_vertices : int
        Desired vertex count, ``4 <= target_vertices < n``.
    rel_tol : float
        Accepted relative deviation ``|n_out - target| / target``.
    max_iter : int
        Decimation tries; the closest result is returned (with a warning) if none is within
        ``rel_tol``.
    aggressiveness : float
        ``fast_simplification``'s ``agg``: lower values preserve geometry better but may not
        reach the target.
    preserve_border : bool
        Forbid collapses touching open-boundary vertices (keeps the boundary curve exactly;
        then the vertex count cannot fall below the number of boundary vertices).
    source : str
        Name used in messages.

    Returns
    -------
    vertices : ndarray, float64, shape (n_out, 3)
        New positions (collapsed vertices move to the quadric optimum; they are not a
        subset of the input vertices).
    faces : ndarray, int64, shape (m_out, 3)

    Raises
    ------
    ValueError
        Invalid mesh (see ``validate_mesh``) or a target outside ``[4, n)``.

    Notes
    -----
    The result is checked for being one connected, manifold component. Quadric collapses
    occasionally fold the surface (two faces on the same three vertices) in one collapse
    order and not in a slightly different one, so a broken result is replaced by the nearest
    ``aggressiveness`` (±0.5 … ±2) that gives a clean result within ``rel_tol`` (logged).
    If none does, the broken result is returned with a warning naming the violation (the
    caller decides whether it is acceptable; the FEM spectrum refuses duplicate faces).
    """
    v, f = validate_mesh(vertices, faces, source=source, dim=(3,))
    n = v.shape[0]
    target = int(target_vertices)
    if not 4 <= target < n:
        raise InputError(
            f"{source}: target_vertices must be in [4, {n}) for a mesh with {n} vertices, "
            f"got {target_vertices}."
        )
    face_target = target * f.shape[0] / n
    best = None  # (vertices, faces, face count)
    for _ in range(max_iter):
        count = int(np.clip(round(face_target), 2, f.shape[0] - 1))
        v_out, f_out = _simplify(v, f, count, aggressiveness, preserve_border)
        n_out = v_out.shape[0]
        if best is None or abs(n_out - target) < abs(best[0].shape[0] - target):
            best = (v_out, f_out, count)
        if abs(n_out - target) <= rel_tol * target:
            break
        face_target = count * target / max(n_out, 1)
        if int(np.clip(round(face_target), 2, f.shape[0] - 1)) == count:
            break  # the update is stuck: another try would repeat this one
    problem = _topology_problem(best[0], best[1], source)
    if problem is not None:
        # A collapse early in the sequence can fold the surface (leave two faces on the same
        # three vertices); the fold then survives every later face count (measured on an ICT
        # face: all counts ±12 around the target folded) but not a slightly different
        # collapse order. Take the nearest aggressiveness whose result is a clean single
        # manifold component within rel_tol, if one is.
        for delta in _NEIGHBOUR_AGGRESSIVENESS:
            agg = aggressiveness + delta
            v_out, f_out = _simplify(v, f, best[2], agg, preserve_border)
            if abs(v_out.shape[0] - target) <= rel_tol * target and (
                _topology_problem(v_out, f_out, source) is None
            ):
                log.info(
                    "%s: decimation with aggressiveness %g was not manifold (%s); used %g",
                    source,
                    aggressiveness,
                    problem,
                    agg,
                )
                best, problem = (v_out, f_out, best[2]), None
                break
    v_out, f_out, _ = best
    n_out = v_out.shape[0]
    if abs(n_out - target) > rel_tol * target:
        log.warning(
            "%s: decimation reached %d vertices for a target of %d (outside %.0f%%) after %d tries",
            source,
            n_out,
            target,
            100 * rel_tol,
            max_iter,
        )
    if problem is not None:
        log.warning("%s", problem)
    return v_out, f_out


# aggressiveness offsets tried, nearest first, when the decimated mesh is not one manifold
# component (all keep agg > 0)
_NEIGHBOUR_AGGRESSIVENESS = (-0.5, 0.5, -1.0, 1.0, -1.5, 1.5, -2.0, 2.0)


def _simplify(v, f, count: int, aggressiveness: float, preserve_border: bool):
    v_out, f_out = fast_simplification.simplify(
        v, f, target_count=count, agg=aggressiveness, preserve_border=preserve_border
    )
    return _drop_unreferenced(np.asarray(v_out), np.asarray(f_out, dtype=np.int64))


def _drop_unreferenced(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used = np.unique(f)
    if used.size == v.shape[0]:
        return v, f
    new_index = np.full(v.shape[0], -1, dtype=np.int64)
    new_index[used] = np.arange(used.size)
    return v[used], new_index[f]


def _topology_problem(v: np.ndarray, f: np.ndarray, source: str) -> str | None:
    """Why the decimated mesh is not one manifold component, or None when it is."""
    n_comp, _ = connected_components(f, v.shape[0])
    if n_comp != 1:
        return f"{source}: decimated mesh has {n_comp} connected components"
    try:
        check_manifold(f, source=f"{source} (decimated)")
    except ValueError as err:
        return str(err)
    return None


def barycentric_coordinates(
    full_vertices, full_faces, query_points
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point on a triangle mesh for each query, as (face, barycentric coordinates).

    Parameters
    ----------
    full_vertices : array_like, float, shape (n, 3)
        The full-resolution template.
    full_faces : array_like, int, shape (m, 3)
    query_points : array_like, float, shape (q, 3)
        Typically the vertices of the decimated template.

    Returns
    -------
    face_idx : ndarray, int64, shape (q,)
        Face of ``full_faces`` holding the closest point.
    bary : ndarray, float64, shape (q, 3)
        Barycentric coordinates of the closest point in that face, non-negative and summing
        to 1 (the closest point of a triangle lies inside or on it; round-off is clipped).
    """
    v, f = validate_mesh(full_vertices, full_faces, source="full template", dim=(3,))
    q = np.asarray(query_points, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise InputError(f"query_points must have shape (q, 3), got {q.shape}.")
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    closest, _, face_idx = trimesh.proximity.closest_point(mesh, q)
    face_idx = np.asarray(face_idx, dtype=np.int64)
    bary = trimesh.triangles.points_to_barycentric(v[f[face_idx]], closest)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(axis=1, keepdims=True)
    return face_idx, bary


def apply_barycentric(shape_vertices, full_faces, face_idx, bary) -> np.ndarray:
    """Evaluate fixed barycentric coordinates on shapes sharing the template's connectivity.

    Parameters
    ----------
    shape_vertices : array_like, float, shape (..., n, 3)
        One or a batch of shapes in vertex correspondence with the full template.
    full_faces : array_like, int, shape (m, 3)
    face_idx : array_like, int, shape (q,)
    bary : array_like, float, shape (q, 3)
        From :func:`barycentric_coordinates`.

    Returns
    -------
    points : ndarray, shape (..., q, 3)
        ``sum_k bary[:, k] * shape[..., full_faces[face_idx, k], :]``; dtype follows the
        inputs (float32 shapes with float64 weights give float64).
    """
    s = np.asarray(shape_vertices)
    f = np.asarray(full_faces, dtype=np.int64)
    fi = np.asarray(face_idx, dtype=np.int64)
    b = np.asarray(bary)
    if s.ndim < 2 or s.shape[-1] != 3:
        raise InputError(f"shape_vertices must have shape (..., n, 3), got {s.shape}.")
    if fi.ndim != 1 or b.shape != (fi.size, 3):
        raise InputError(f"face_idx (q,) and bary (q, 3) must match, got {fi.shape} and {b.shape}.")
    corners = f[fi]  # (q, 3) vertex indices
    if corners.size and corners.max() >= s.shape[-2]:
        raise InputError(
            f"full_faces reference vertex {int(corners.max())} but shapes have "
            f"{s.shape[-2]} vertices; shapes must be in correspondence with the full template."
        )
    return np.einsum("...qkd,qk->...qd", s[..., corners, :], b)


def barycentric_transfer(full_vertices, full_faces, decimated_vertices, shapes) -> np.ndarray:
    """Carry shapes in correspondence with a full template onto its decimated version.

    Parameters
    ----------
    full_vertices : array_like, float, shape (n, 3)
        Full-resolution template.
    full_faces : array_like, int, shape (m, 3)
    decimated_vertices : array_like, float, shape (q, 3)
        Vertices of the decimated template (e.g. from :func:`decimate`); its faces become
        the connectivity of the returned shapes.
    shapes : array_like, float, shape (..., n, 3)

    Returns
    -------
    ndarray, shape (..., q, 3)
        Each shape evaluated at the closest points of the decimated vertices on the template.
    """
    face_idx, bary = barycentric_coordinates(full_vertices, full_faces, decimated_vertices)
    return apply_barycentric(shapes, full_faces, face_idx, bary)
