"""Validation and topology checks for triangle meshes.

Every function here either returns canonical arrays or raises a ``ValueError`` whose message
names the source, the problem, the offending indices and what to do about it. Nothing is
patched silently; cleaning lives in :mod:`spec2shape.geometry.io` (``clean_mesh``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _csgraph_components

from spec2shape.errors import InputError

__all__ = [
    "validate_mesh",
    "degenerate_faces",
    "connected_components",
    "check_manifold",
    "manifold_fans",
    "largest_component",
]

# A face is degenerate when twice its area is below this fraction of its longest edge
# squared, i.e. when its smallest height is below 1e-6 of its longest edge. The FEM assembly
# takes the area from the Gram determinant |e1|²|e2|² − (e1·e2)², whose cancellation leaves
# round-off of ~sqrt(eps) ≈ 1.5e-8 of |e1||e2| in twice the area: below ~1e-7 a sliver's
# Jacobian can come out zero (NaN element matrices); 1e-6 keeps a 60× margin.
DEGENERATE_RELATIVE_TOL = 1e-6


def degenerate_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: faces with a repeated vertex or twice the area at most
    ``DEGENERATE_RELATIVE_TOL`` times the longest edge squared.

    The one rule shared by :func:`validate_mesh` and ``geometry.io.clean_mesh``, so that a
    cleaned mesh always validates. Twice the area is the norm of the cross product of two
    edges (2-D vertices get z = 0): for a collinear triple it is at round-off level,
    ~1e-16 |e|², well below the tolerance, whereas the Gram determinant
    |e1|²|e2|² − (e1·e2)² loses half the digits to cancellation (~1e-8 |e|²), which made
    the two callers disagree on the same face.

    Parameters
    ----------
    vertices : (n, 2) or (n, 3) float64
    faces : (m, 3) int64, indices in [0, n)
    """
    v = vertices if vertices.shape[1] == 3 else np.pad(vertices, ((0, 0), (0, 1)))
    p0, p1, p2 = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    e1, e2, e3 = p1 - p0, p2 - p0, p2 - p1
    twice_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    longest_sq = np.maximum(np.maximum((e1 * e1).sum(1), (e2 * e2).sum(1)), (e3 * e3).sum(1))
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
    repeated |= faces[:, 2] == faces[:, 0]
    return repeated | (twice_area <= DEGENERATE_RELATIVE_TOL * longest_sq)


# Coordinates must span a range whose 4th power is a normal float64 (the FEM assembly forms
# Gram determinants |e1|²|e2|² of edge vectors): |x|⁴ < 1.8e308 needs |x| < 1e77, and
# |x|⁴ > 2.2e-308 needs |x| > 1e-77. The bounds below leave 27 decades of head-room on both
# sides and still cover every physical unit (1e-50 m to 1e50 m).
MAX_EXTENT = 1e50
MIN_EXTENT = 1e-50

_MAX_LISTED = 10


def _list_indices(idx: np.ndarray) -> str:
    """Format at most ``_MAX_LISTED`` indices, noting how many were left out."""
    idx = np.asarray(idx).ravel()
    shown = ", ".join(str(int(i)) for i in idx[:_MAX_LISTED])
    if idx.size > _MAX_LISTED:
        shown += f", ... ({idx.size} in total)"
    return f"[{shown}]"


def _edge_keys(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges of all faces, as sorted (lo, hi) pairs in face-major order.

    Returns
    -------
    lo, hi : ndarray, int64, shape (3*m,)
        Endpoints of edge ``j`` of face ``f`` at position ``3*f + j``; edge ``j`` joins local
        vertices ``j`` and ``(j+1) % 3``.
    key : ndarray, int64, shape (3*m,)
        ``lo * (max_index + 1) + hi``, a unique integer per undirected edge.
    """
    a = faces.ravel()
    b = np.roll(faces, -1, axis=1).ravel()
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    base = np.int64(faces.max()) + 1 if faces.size else np.int64(1)
    return lo, hi, lo * base + hi


def validate_mesh(
    vertices, faces, *, source: str = "mesh", dim: tuple[int, ...] = (2, 3)
) -> tuple[np.ndarray, np.ndarray]:
    """Check a triangle mesh and return it in canonical dtypes.

    Parameters
    ----------
    vertices : array_like, shape (n, d)
        Vertex coordinates, any real dtype; ``d`` must be in ``dim``.
    faces : array_like, shape (m, 3)
        Vertex indices of the triangles, any integer dtype (integral floats are rejected).
    source : str
        Name used in error messages (e.g. a file path or ``"shape 17"``).
    dim : tuple of int
        Allowed ambient dimensions.

    Returns
    -------
    vertices : ndarray, float64, shape (n, d)
    faces : ndarray, int64, shape (m, 3)

    Raises
    ------
    ValueError
        Wrong shapes or dtypes, no faces, NaN/inf coordinates (offending vertex indices are
        named), coordinates spanning more than ``MAX_EXTENT`` or less than ``MIN_EXTENT``
        (where float64 FEM matrices overflow or underflow: rescale), face indices out of
        ``[0, n)``, faces with a repeated vertex or (near) zero area (offending face indices
        are named).
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] not in dim:
        raise InputError(
            f"{source}: vertices must have shape (n, d) with d in {tuple(dim)}, got shape "
            f"{v.shape}; pass one row of coordinates per vertex."
        )
    if not (np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)):
        raise InputError(f"{source}: vertices must be real numbers, got dtype {v.dtype}.")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InputError(
            f"{source}: faces must have shape (m, 3) (triangles), got shape {f.shape}; "
            "triangulate polygons first (geometry.io.load_mesh does this)."
        )
    if f.shape[0] == 0:
        raise InputError(f"{source}: the mesh has no faces.")
    if not np.issubdtype(f.dtype, np.integer):
        raise InputError(
            f"{source}: faces must have an integer dtype, got {f.dtype}; cast explicitly "
            "after checking the values are integral."
        )
    v = v.astype(np.float64, copy=False)
    f = f.astype(np.int64, copy=False)
    n = v.shape[0]

    bad_v = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if bad_v.size:
        raise InputError(
            f"{source}: {bad_v.size} vertices have NaN or infinite coordinates, vertex "
            f"indices {_list_indices(bad_v)}; repair or remove them."
        )
    _check_extent(v, source)
    bad_f = np.flatnonzero(((f < 0) | (f >= n)).any(axis=1))
    if bad_f.size:
        raise InputError(
            f"{source}: {bad_f.size} faces reference vertex indices outside [0, {n}), face "
            f"indices {_list_indices(bad_f)} (first: {f[bad_f[0]].tolist()}); faces must use "
            "0-based indices into the vertex array."
        )
    bad_f = np.flatnonzero(degenerate_faces(v, f))
    if bad_f.size:
        raise InputError(
            f"{source}: {bad_f.size} degenerate (zero-area or repeated-vertex) faces, face "
            f"indices {_list_indices(bad_f)}; remove them (geometry.io.clean_mesh) before "
            "computing spectra."
        )
    return v, f


def _check_extent(v: np.ndarray, source: str) -> None:
    """Refuse coordinates whose range over- or underflows the FEM's 4th powers (see above)."""
    with np.errstate(over="ignore", invalid="ignore"):
        extent = float(np.max(v.max(axis=0) - v.min(axis=0)))
    if not np.isfinite(extent) or extent > MAX_EXTENT:
        raise InputError(
            f"{source}: the coordinates span {extent:.3g} length units, more than "
            f"{MAX_EXTENT:.0e}: the FEM matrices (4th powers of edge lengths) would overflow "
            "float64. Rescale the vertices, e.g. divide them by their bounding-box diagonal "
            "(eigenvalues scale as 1/s² under a scaling by s)."
        )
    if 0 < extent < MIN_EXTENT:
        raise InputError(
            f"{source}: the coordinates span only {extent:.3g} length units, less than "
            f"{MIN_EXTENT:.0e}: the FEM matrices (4th powers of edge lengths) would underflow "
            "float64 and every face would look degenerate. Rescale the vertices, e.g. divide "
            "them by their bounding-box diagonal (eigenvalues scale as 1/s² under a scaling "
            "by s)."
        )


def connected_components(faces, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of the vertex graph of a triangle mesh.

    Two vertices are connected when they share a face. Vertices referenced by no face are
    components of their own.

    Parameters
    ----------
    faces : array_like, int, shape (m, 3)
    n_vertices : int

    Returns
    -------
    n_components : int
    labels : ndarray, int64, shape (n_vertices,)
        Component label of every vertex, in ``[0, n_components)``.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    rows = f.ravel()
    cols = np.roll(f, -1, axis=1).ravel()
    graph = sp.coo_matrix(
        (np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n_vertices, n_vertices)
    )
    n_comp, labels = _csgraph_components(graph, directed=False)
    return int(n_comp), labels.astype(np.int64)


def _edge_slots(f: np.ndarray):
    """Edge slots grouped by undirected edge.

    Returns ``lo, hi`` (endpoints of slot ``3*face + j``), ``order`` (slots sorted by edge),
    ``start`` and ``counts`` (slots of edge ``u`` are ``order[start[u]:start[u] + counts[u]]``).
    """
    lo, hi, key = _edge_keys(f)
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    order = np.argsort(inverse, kind="stable")
    start = np.cumsum(counts) - counts
    return lo, hi, order, start, counts


def _corner_fans(f: np.ndarray, order, start, counts) -> np.ndarray:
    """Fan label of every corner ``3*face + j`` (one label per fan of faces around a vertex).

    For every edge (a, b) shared by exactly two faces f and g, the corner of a in f is joined
    to the corner of a in g, and likewise for b; edges with one face (boundary) or with more
    than two faces (non-manifold) join nothing. The corners of one vertex then form one graph
    component per fan, so a manifold vertex has exactly one label.
    """
    m = f.shape[0]
    first_of_pair = start[counts == 2]
    e_f = order[first_of_pair]  # edge slot 3*f + j in face f
    e_g = order[first_of_pair + 1]  # the same edge in face g
    face_f, j_f = e_f // 3, e_f % 3
    face_g, j_g = e_g // 3, e_g % 3
    # Edge slot j joins local vertices j and j+1; find the corner of each endpoint in g.
    a_f, b_f = j_f, (j_f + 1) % 3
    va = f[face_f, a_f]
    a_g = np.where(f[face_g, j_g] == va, j_g, (j_g + 1) % 3)
    b_g = np.where(a_g == j_g, (j_g + 1) % 3, j_g)
    rows = np.concatenate([3 * face_f + a_f, 3 * face_f + b_f])
    cols = np.concatenate([3 * face_g + a_g, 3 * face_g + b_g])
    graph = sp.coo_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(3 * m,) * 2)
    _, corner_label = _csgraph_components(graph, directed=False)
    return corner_label


def _duplicate_face_groups(f: np.ndarray) -> list[np.ndarray]:
    """Groups (ascending face indices) of faces with the same vertex set, any orientation."""
    _, inverse, counts = np.unique(
        np.sort(f, axis=1), axis=0, return_inverse=True, return_counts=True
    )
    inverse = inverse.ravel()
    return [np.flatnonzero(inverse == u) for u in np.flatnonzero(counts > 1)[:_MAX_LISTED]]


_NONMANIFOLD_FIX = (
    "repair the mesh at its source, or cut it apart there with "
    "geometry.io.clean_mesh(vertices, faces, split_nonmanifold=True), which detaches the "
    "sheets that meet there (pass component='largest' to mesh_spectrum if that leaves several "
    "pieces)"
)


def check_manifold(faces, *, source: str = "mesh") -> None:
    """Raise unless the mesh is an (orientation-agnostic) 2-manifold, possibly with boundary.

    The FEM spectrum is defined for 2-manifolds: a duplicated face counts its area twice, an
    edge shared by three or more faces and a vertex where two surface sheets touch ("bow
    tie") couple sheets that a surface does not couple, and all of them shift eigenvalues
    without any numerical sign. Checks, in this order, that no face is duplicated (same
    three vertices in any order, so also a reversed copy), that every edge belongs to at
    most two faces, and that the faces around every vertex form a single fan.

    Parameters
    ----------
    faces : array_like, int, shape (m, 3)
    source : str
        Name used in error messages.

    Raises
    ------
    ValueError
        Naming the duplicated faces, the non-manifold edges (as vertex pairs, with their
        faces) or vertices (with their faces), and the fix.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f.shape[0] == 0:
        return
    groups = _duplicate_face_groups(f)
    if groups:
        n_dup = int(np.unique(np.sort(f, axis=1), axis=0).shape[0])
        shown = "; ".join(
            f"faces {g.tolist()} = {f[g[0]].tolist()}"
            + (" (one reversed)" if any(_reversed(f[g[0]], f[i]) for i in g[1:]) else "")
            for g in groups
        )
        raise InputError(
            f"{source}: {f.shape[0] - n_dup} faces duplicate another face (same three "
            f"vertices, in any order): {shown}{' ...' if len(groups) >= _MAX_LISTED else ''}; "
            "a duplicate counts its area twice. Remove them with "
            "geometry.io.clean_mesh(vertices, faces)."
        )

    lo, hi, order, start, counts = _edge_slots(f)
    over = np.flatnonzero(counts > 2)
    if over.size:
        listed = []
        for u in over[:_MAX_LISTED]:
            slots = order[start[u] : start[u] + counts[u]]
            p = slots[0]
            listed.append(f"({int(lo[p])}, {int(hi[p])}) in faces {(slots // 3).tolist()}")
        raise InputError(
            f"{source}: {over.size} non-manifold edges shared by more than two faces: "
            f"{'; '.join(listed)}{' ...' if over.size > _MAX_LISTED else ''}; "
            f"{_NONMANIFOLD_FIX}."
        )

    corner_label = _corner_fans(f, order, start, counts)
    corner_vertex = f.ravel()
    fans = np.unique(np.stack([corner_vertex, corner_label], axis=1), axis=0)[:, 0]
    fan_vertices, fan_counts = np.unique(fans, return_counts=True)
    bad = fan_vertices[fan_counts > 1]
    if bad.size:
        listed = "; ".join(
            f"{int(b)} in faces {np.flatnonzero((f == b).any(axis=1)).tolist()}"
            for b in bad[:_MAX_LISTED]
        )
        raise InputError(
            f"{source}: {bad.size} non-manifold vertices where separate surface sheets touch "
            f"at a point: vertex {listed}{' ...' if bad.size > _MAX_LISTED else ''}; "
            f"{_NONMANIFOLD_FIX}."
        )


def _reversed(a: np.ndarray, b: np.ndarray) -> bool:
    """True when triangle ``b`` is ``a`` with the opposite orientation."""
    return any(np.array_equal(np.roll(a[::-1], s), b) for s in range(3))


def manifold_fans(faces) -> tuple[np.ndarray, np.ndarray]:
    """Cut a triangle set along its non-manifold edges and vertices.

    Every corner (face, local vertex) gets the fan it belongs to: faces around a vertex are
    in one fan when they are joined through edges shared by exactly two faces. A new vertex
    per (vertex, fan) then makes a mesh in which every edge has at most two faces and every
    vertex one fan (Guéziec et al. 2001, "Cutting and stitching"); a manifold mesh is
    returned unchanged. Duplicate faces must be removed first (they are their own fan).

    Parameters
    ----------
    faces : array_like, int, shape (m, 3)

    Returns
    -------
    faces : ndarray, int64, shape (m, 3)
        Faces over the new vertices.
    source_vertex : ndarray, int64, shape (n_new,)
        Input vertex of every new vertex (ascending, so new vertices keep the input order
        and the copies of one vertex are adjacent).
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f.shape[0] == 0:
        return f.copy(), np.zeros(0, dtype=np.int64)
    _, _, order, start, counts = _edge_slots(f)
    corner_label = _corner_fans(f, order, start, counts)
    pairs, new_id = np.unique(
        np.stack([f.ravel(), corner_label], axis=1), axis=0, return_inverse=True
    )
    return new_id.reshape(-1, 3).astype(np.int64), pairs[:, 0].astype(np.int64)


class DisconnectedMeshError(InputError):
    """A mesh of several connected components where one was required.

    Attributes
    ----------
    n_components : int
    n_coincident : int
        Vertices lying exactly on another vertex (:func:`coincident_vertices`): a seam whose
        vertices are duplicated splits a surface into pieces that welding rejoins.
    """

    def __init__(self, message: str, n_components: int, n_coincident: int):
        super().__init__(message)
        self.n_components = n_components
        self.n_coincident = n_coincident


def coincident_vertices(vertices) -> int:
    """Number of vertices at exactly the position of another (lower-index) vertex.

    A mesh exported with its texture or normal seams split (every seam vertex written twice,
    the faces on either side using different copies) falls apart into connected pieces
    along the seams although the surface is closed; merging the exact duplicates
    (:func:`spec2shape.geometry.io.clean_mesh`, ``tol=0``) restores it.
    """
    v = np.asarray(vertices)
    return int(v.shape[0] - np.unique(v, axis=0).shape[0]) if v.size else 0


def pinch_note(vertices, source: str = "mesh") -> str:
    """The warning for vertices of one connected surface that lie exactly on one another
    ('' if none): the surface touches itself there (a vertex moved onto another, two sheets
    glued at a point), so its spectrum is the pinched surface's, lower than intended."""
    v = np.asarray(vertices)
    if not v.size:
        return ""
    _, first, inverse, counts = np.unique(
        v, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    dup = np.flatnonzero(counts[inverse.ravel()] > 1)
    if not dup.size:
        return ""
    n = int(v.shape[0] - counts.size)
    a = int(first[inverse.ravel()[dup[0]]])
    b = int(next(i for i in dup if i != a))
    return (
        f"{source}: {n} vertices of one connected surface lie exactly on another vertex "
        f"(first: vertex {b} at the position of vertex {a}): the surface touches itself "
        "there, and its spectrum is that of the pinched surface, not of the intended one; "
        "check the mesh (move the vertex back, or rebuild the faces around it)."
    )


WELD_FIX = (
    "weld the duplicates first (geometry.io.clean_mesh(vertices, faces), or "
    "`python src/spectrum.py <mesh> --weld`, whose .evals.npy is a valid input)"
)


def seam_note(n_coincident: int) -> str:
    """The sentence that reports coincident vertices and the weld that fixes them ('' if 0)."""
    if not n_coincident:
        return ""
    return (
        f" {n_coincident} vertices lie exactly on another vertex: a seam with duplicated "
        f"vertices, not a real gap, may have split the surface; {WELD_FIX}."
    )


def largest_component(vertices, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the connected component with the most vertices.

    Parameters
    ----------
    vertices : array_like, shape (n, d)
    faces : array_like, int, shape (m, 3)

    Returns
    -------
    vertices : ndarray, shape (n_kept, d)
        Vertices of the largest component, in their original relative order.
    faces : ndarray, int64, shape (m_kept, 3)
        Its faces, re-indexed into the returned vertices.
    kept_vertex_index : ndarray, int64, shape (n_kept,)
        Original index of every returned vertex.

    Notes
    -----
    Vertices referenced by no face are singleton components and are never kept unless the
    mesh has no faces at all. Ties are broken towards the component containing the
    lowest vertex index.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = v.shape[0]
    _, labels = connected_components(f, n)
    referenced = np.zeros(n, dtype=bool)
    referenced[f.ravel()] = True
    sizes = np.bincount(labels[referenced], minlength=labels.max() + 1)
    best = int(np.argmax(sizes))
    keep = np.flatnonzero((labels == best) & referenced)
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    face_keep = labels[f[:, 0]] == best
    return v[keep], new_index[f[face_keep]], keep
