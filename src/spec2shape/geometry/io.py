"""Reading, writing and cleaning triangle meshes and point clouds.

All loaders return plain numpy arrays: vertices ``float64 (n, 3)`` and faces ``int64 (m, 3)``
(0-based), in the file's vertex order. Polygons are split into triangle fans. A trailing
``.gz`` on any supported name (``face.obj.gz``, ``cloud.ply.gz``) is decompressed in memory.

OBJ files are parsed by :func:`load_obj_raw`, not by trimesh: trimesh merges each ``v``
index with its ``vt``/``vn`` indices into a new vertex, so a textured OBJ (e.g. ICT-FaceKit,
26,719 ``v`` lines) comes back with more vertices than the file has and in another order,
which destroys the vertex correspondence between shapes stored as separate files.
"""

from __future__ import annotations

import gzip
import io
import logging
import os
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as _csgraph_components
from scipy.spatial import cKDTree

from spec2shape.errors import InputError, MissingFileError
from spec2shape.geometry.checks import degenerate_faces, manifold_fans

__all__ = [
    "CleanReport",
    "MESH_FORMATS",
    "NoFacesError",
    "POINT_FORMATS",
    "check_readable",
    "clean_mesh",
    "load_mesh",
    "load_obj_raw",
    "load_points",
    "save_mesh",
]

log = logging.getLogger(__name__)

MESH_FORMATS = ("obj", "ply", "off", "stl")


class NoFacesError(InputError):
    """A mesh file that holds vertices only (a point cloud: :func:`load_points` reads it)."""


SAVE_FORMATS = ("obj", "ply", "off")
POINT_FORMATS = ("ply", "xyz", "npy")

# Text formats: 17 significant digits round-trip every float64 exactly.
_TEXT_DIGITS = 17


def _split_name(path: str | os.PathLike) -> tuple[str, bool]:
    """Return ``(extension without dot, lower case, gzipped?)`` of a file name."""
    name = os.fspath(path).lower()
    gz = name.endswith(".gz")
    if gz:
        name = name[:-3]
    ext = os.path.splitext(name)[1].lstrip(".")
    return ext, gz


def check_readable(path, what: str = "file") -> None:
    """Refuse a path that does not exist, is a directory, cannot be read or is empty, naming
    it (before any parsing)."""
    src = os.fspath(path)
    if os.path.isdir(src):
        raise InputError(f"{src} is a directory; pass a {what} file.")
    if not os.path.isfile(src):
        raise MissingFileError(f"{src} does not exist; pass an existing {what} file.")
    try:
        with open(src, "rb") as fh:
            fh.read(1)
    except OSError as err:
        raise InputError(
            f"{src} cannot be read ({err.strerror or err}); check its permissions "
            f"(chmod u+r {src}) or pass a readable {what} file."
        ) from None
    if os.path.getsize(src) == 0:
        raise InputError(f"{src} is empty (0 bytes); pass a {what} file with content.")


def _file_format(path, allowed: tuple[str, ...], what: str, read: bool = True) -> tuple[str, bool]:
    """The extension (checked against ``allowed``) of a file to read or write.

    A directory is refused as such (not as "format '.'"); a file to read is checked to
    exist and hold bytes after its extension (:func:`check_readable`).
    """
    if os.path.isdir(os.fspath(path)):
        raise InputError(f"{os.fspath(path)} is a directory; pass a {what} file.")
    ext, gz = _split_name(path)
    if ext not in allowed:
        exts = ", ".join(f".{e}" for e in allowed)
        raise InputError(
            f"{os.fspath(path)}: unsupported {what} format '.{ext}'; use one of {exts} "
            "(optionally followed by .gz)."
        )
    if read:
        check_readable(path, what)
    return ext, gz


def _read_bytes(path, gz: bool) -> bytes:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"No such file: {path}")
    with open(path, "rb") as fh:
        data = fh.read()
    if gz:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as err:
            raise InputError(f"{path}: not a valid gzip file ({err}).") from err
    return data


def _fan(poly: list[int]) -> list[tuple[int, int, int]]:
    """Triangles ``(p0, p_i, p_{i+1})`` of the fan of a polygon around its first corner."""
    return [(poly[0], poly[i], poly[i + 1]) for i in range(1, len(poly) - 1)]


def load_obj_raw(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read the ``v`` and ``f`` records of an OBJ file, keeping the file's vertex order.

    Texture and normal indices (``f 3/7/2``) are ignored: only the part of each face token
    before the first ``/`` is used. Negative (relative) indices refer to the vertices read
    so far (``-1`` is the last one). Polygons are split into fans around their first corner.
    ``vt``, ``vn``, groups, materials and lines are skipped.

    Parameters
    ----------
    path : str or path-like
        ``name.obj`` or ``name.obj.gz``.

    Returns
    -------
    vertices : ndarray, float64, shape (n, 3)
        One row per ``v`` line, in file order (extra components such as ``w`` or vertex
        colours are dropped).
    faces : ndarray, int64, shape (m, 3)
        0-based triangle vertex indices; a k-gon gives k - 2 consecutive rows.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Malformed ``v``/``f`` lines, faces with fewer than 3 corners, indices that point
        outside the vertex list or a file with no faces; the message names the line.
    """
    _file_format(path, ("obj",), "OBJ")
    _, gz = _split_name(path)
    text = _read_bytes(path, gz).decode("utf-8", errors="replace")
    src = os.fspath(path)
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            try:
                verts.append([float(parts[1]), float(parts[2]), float(parts[3])])
            except (IndexError, ValueError) as err:
                raise InputError(
                    f"{src}:{lineno}: malformed vertex line {line.strip()!r}; expected 'v x y z'."
                ) from err
        elif parts[0] == "f":
            tokens = parts[1:]
            n_now = len(verts)
            poly = []
            for tok in tokens:
                try:
                    idx = int(tok.split("/", 1)[0])
                except ValueError as err:
                    raise InputError(
                        f"{src}:{lineno}: malformed face token {tok!r}; expected an integer "
                        "vertex index before the first '/'."
                    ) from err
                # OBJ is 1-based; negative indices count back from the latest vertex.
                idx = idx - 1 if idx > 0 else n_now + idx
                if idx < 0 or idx >= n_now:
                    raise InputError(
                        f"{src}:{lineno}: face index {tok!r} does not refer to one of the "
                        f"{n_now} vertices defined before this line."
                    )
                poly.append(idx)
            if len(poly) < 3:
                raise InputError(
                    f"{src}:{lineno}: face with {len(poly)} corners; a face needs at least 3."
                )
            tris.extend(_fan(poly))
    if not tris:
        raise InputError(f"{src}: no 'f' lines found; the file holds no surface.")
    return np.asarray(verts, dtype=np.float64).reshape(-1, 3), np.asarray(tris, dtype=np.int64)


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Load a triangle mesh from ``.obj``, ``.ply``, ``.off`` or ``.stl`` (each also ``.gz``).

    PLY/OFF/STL go through trimesh with ``process=False`` (no vertex merging or reordering);
    OBJ goes through :func:`load_obj_raw` (see the module docstring for why). Polygons are
    triangulated. STL stores a triangle soup (three vertices per face); run
    :func:`clean_mesh` to merge them.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    vertices : ndarray, float64, shape (n, 3)
        In file order.
    faces : ndarray, int64, shape (m, 3)
        0-based. For PLY/OFF files mixing triangles and larger polygons trimesh may group
        faces by polygon size, so face order (not vertex order) can differ from the file.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Unsupported extension, unreadable file, or a file without faces (a point cloud:
        use :func:`load_points`).
    """
    ext, gz = _file_format(path, MESH_FORMATS, "mesh")
    if ext == "obj":
        return load_obj_raw(path)
    data = _read_bytes(path, gz)
    src = os.fspath(path)
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=ext, process=False, force="mesh")
    except Exception as err:  # trimesh raises many types on corrupt input
        raise InputError(f"{src}: could not be read as {ext.upper()} ({err}).") from err
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    if faces.size == 0:
        raise NoFacesError(
            f"{src}: the file has no faces; it is a point cloud, read it with load_points."
        )
    return np.asarray(mesh.vertices, dtype=np.float64), faces.reshape(-1, 3)


def save_mesh(path: str | os.PathLike, vertices, faces) -> None:
    """Write a triangle mesh to ``.ply`` (binary, float64), ``.obj`` or ``.off``, optionally
    ``.gz``.

    Vertex and face order are written as given (no processing). Coordinates survive a round
    trip through :func:`load_mesh` exactly (PLY stores doubles, OBJ/OFF 17 significant
    digits).

    Parameters
    ----------
    path : str or path-like
        Target file; its parent directory must exist.
    vertices : array_like, float, shape (n, 3)
    faces : array_like, int, shape (m, 3)
        0-based.
    """
    ext, gz = _file_format(path, SAVE_FORMATS, "mesh output", read=False)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(
            f"{os.fspath(path)}: save_mesh needs vertices (n, 3) and faces (m, 3), got "
            f"{v.shape} and {f.shape}."
        )
    # Written here rather than by trimesh, whose exporters store PLY coordinates as float32
    # and round OBJ/OFF coordinates to a fixed number of decimals.
    if ext == "ply":
        header = (
            "ply\nformat binary_little_endian 1.0\n"
            f"element vertex {v.shape[0]}\n"
            "property double x\nproperty double y\nproperty double z\n"
            f"element face {f.shape[0]}\n"
            "property list uchar int vertex_indices\nend_header\n"
        )
        rows = np.empty(f.shape[0], dtype=[("n", "u1"), ("idx", "<i4", (3,))])
        rows["n"], rows["idx"] = 3, f
        data = header.encode("ascii") + v.astype("<f8").tobytes() + rows.tobytes()
    else:
        coords = [" ".join(f"{c:.{_TEXT_DIGITS}g}" for c in row) for row in v.tolist()]
        if ext == "obj":
            lines = [f"v {c}" for c in coords]
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
        else:
            lines = ["OFF", f"{v.shape[0]} {f.shape[0]} 0", *coords]
            lines += [f"3 {a} {b} {c}" for a, b, c in f.tolist()]
        data = ("\n".join(lines) + "\n").encode("ascii")
    if gz:
        data = gzip.compress(data)
    with open(path, "wb") as fh:
        fh.write(data)


def load_points(path: str | os.PathLike) -> np.ndarray:
    """Load a point cloud from ``.ply`` (vertices; faces, if any, are ignored), ``.xyz``
    (whitespace-separated text, first three columns) or ``.npy``; ``.ply``/``.xyz`` may be
    gzipped.

    Returns
    -------
    points : ndarray, float64, shape (p, 3)

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Unsupported extension, wrong array shape or non-finite coordinates.
    """
    ext, gz = _file_format(path, POINT_FORMATS, "point cloud")
    src = os.fspath(path)
    data = _read_bytes(path, gz)
    if ext == "npy":
        pts = np.load(io.BytesIO(data), allow_pickle=False)
    elif ext == "xyz":
        pts = np.loadtxt(io.StringIO(data.decode("utf-8")), ndmin=2)
        if pts.shape[1] < 3:
            raise InputError(f"{src}: .xyz rows need at least 3 columns, got {pts.shape[1]}.")
        pts = pts[:, :3]
    else:
        geom = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
        pts = np.asarray(geom.vertices)
    pts = np.asarray(pts, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise InputError(f"{src}: expected a non-empty (p, 3) point array, got {pts.shape}.")
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if bad.size:
        raise InputError(
            f"{src}: {bad.size} points have NaN/inf coordinates (first {bad[:10].tolist()})."
        )
    return pts


@dataclass(frozen=True)
class CleanReport:
    """What :func:`clean_mesh` changed.

    Attributes
    ----------
    merged_vertices : int
        Vertices removed because they coincided (within ``tol``) with an earlier vertex.
    degenerate_faces : int
        Faces dropped for a repeated vertex (after merging) or (near) zero area.
    duplicate_faces : int
        Faces dropped because another face had the same three vertices.
    unreferenced_vertices : int
        Vertices dropped because no remaining face uses them.
    vertex_map : ndarray, int64, shape (n_in,)
        New index of every input vertex, ``-1`` if it was dropped (the first copy of a vertex
        split by ``split_nonmanifold``).
    face_index : ndarray, int64, shape (m_out,)
        Input index of every output face.
    split_vertices : int
        Vertex copies added by ``split_nonmanifold`` (0 without it).
    source_vertex : ndarray, int64, shape (n_out,), optional
        Input index of every output vertex (None unless ``split_nonmanifold``).
    """

    merged_vertices: int
    degenerate_faces: int
    duplicate_faces: int
    unreferenced_vertices: int
    vertex_map: np.ndarray
    face_index: np.ndarray
    split_vertices: int = 0
    source_vertex: np.ndarray | None = None

    @property
    def changed(self) -> bool:
        return bool(
            self.merged_vertices
            or self.degenerate_faces
            or self.duplicate_faces
            or self.unreferenced_vertices
            or self.split_vertices
        )


def clean_mesh(
    vertices,
    faces,
    *,
    tol: float = 0.0,
    source: str = "mesh",
    split_nonmanifold: bool = False,
) -> tuple[np.ndarray, np.ndarray, CleanReport]:
    """Merge duplicate vertices, drop degenerate/duplicate faces and unreferenced vertices.

    With ``split_nonmanifold`` the mesh is also cut along its non-manifold edges (shared by
    three or more faces) and vertices (where sheets touch at a point), by giving every fan
    of faces around a vertex its own copy of it
    (:func:`spec2shape.geometry.checks.manifold_fans`). The result is a manifold mesh in
    which the sheets that met there are detached from each other: a sheet that continues
    smoothly through an edge or vertex keeps it, a fin or a second sheet touching at a point
    gets its own copies (and may become a separate component); where no two faces continue
    each other, the cut leaves a boundary (Neumann conditions in the spectrum).

    Every change is counted, returned in the report and logged as one warning; nothing is
    dropped silently. The relative order of kept vertices and faces is preserved (a merged
    group is represented by its lowest-index member).

    Parameters
    ----------
    vertices : array_like, float, shape (n, d)
    faces : array_like, int, shape (m, 3)
    tol : float
        Vertices closer than ``tol`` (Euclidean, same units as ``vertices``) are merged,
        transitively. ``0`` merges exact duplicates only.
    source : str
        Name used in the warning and in error messages.
    split_nonmanifold : bool
        Cut the mesh apart at non-manifold edges and vertices (see above).

    Returns
    -------
    vertices : ndarray, float64, shape (n_out, d)
    faces : ndarray, int64, shape (m_out, 3)
    report : CleanReport

    Raises
    ------
    ValueError
        Wrong shapes, non-finite coordinates, indices out of range or ``tol < 0`` — these
        are not cleanable, the input is broken.

    Notes
    -----
    A face is degenerate by ``checks.degenerate_faces`` (twice its area at most
    ``checks.DEGENERATE_RELATIVE_TOL`` times its longest edge squared), the function
    ``validate_mesh`` rejects with, so a cleaned mesh passes validation.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] not in (2, 3) or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(
            f"{source}: clean_mesh needs vertices (n, 2|3) and faces (m, 3), got {v.shape} "
            f"and {f.shape}."
        )
    if not np.issubdtype(f.dtype, np.integer):
        raise InputError(f"{source}: faces must have an integer dtype, got {f.dtype}.")
    f = f.astype(np.int64)
    n, m = v.shape[0], f.shape[0]
    if not np.isfinite(v).all():
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        raise InputError(
            f"{source}: {bad.size} vertices have NaN/inf coordinates (first "
            f"{bad[:10].tolist()}); they cannot be cleaned automatically, repair the input."
        )
    if f.size and (f.min() < 0 or f.max() >= n):
        bad = np.flatnonzero(((f < 0) | (f >= n)).any(axis=1))
        raise InputError(
            f"{source}: {bad.size} faces index outside [0, {n}) (first {bad[:10].tolist()})."
        )
    if tol < 0:
        raise InputError(f"{source}: tol must be >= 0, got {tol}.")

    # 1. Merge: union of all pairs within tol; each group maps to its lowest index.
    pairs = cKDTree(v).query_pairs(r=tol, output_type="ndarray")
    if len(pairs):
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, label = _csgraph_components(graph, directed=False)
        rep = np.full(label.max() + 1, n, dtype=np.int64)
        np.minimum.at(rep, label, np.arange(n))
        merge_to = rep[label]
    else:
        merge_to = np.arange(n)
    merged = int(n - np.unique(merge_to).size)
    f = merge_to[f]

    # 2. Degenerate faces: a repeated vertex or a height below the relative tolerance.
    keep = ~degenerate_faces(v, f)
    degenerate = int((~keep).sum())

    # 3. Duplicate faces (same vertex set, any orientation): keep the first occurrence.
    kept_idx = np.flatnonzero(keep)
    _, first = np.unique(np.sort(f[kept_idx], axis=1), axis=0, return_index=True)
    face_index = kept_idx[np.sort(first)]
    duplicate = int(kept_idx.size - face_index.size)
    f = f[face_index]

    # 4. Unreferenced vertices (including those merged away), order-preserving reindex.
    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    used_idx = np.flatnonzero(used)
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[used_idx] = np.arange(used_idx.size)
    unreferenced = int(n - merged - used_idx.size)
    out_faces, source_vertex, split = new_index[f], None, 0
    if split_nonmanifold:
        # 5. One vertex per fan: out_faces index the copies, source_vertex their input vertex.
        out_faces, copies = manifold_fans(out_faces)
        source_vertex = used_idx[copies]
        split = int(copies.size - used_idx.size)
        first_copy = np.full(used_idx.size, -1, dtype=np.int64)
        first_copy[copies[::-1]] = np.arange(copies.size)[::-1]
        new_index[used_idx] = first_copy
    report = CleanReport(
        merged_vertices=merged,
        degenerate_faces=degenerate,
        duplicate_faces=duplicate,
        unreferenced_vertices=unreferenced,
        vertex_map=new_index[merge_to],
        face_index=face_index,
        split_vertices=split,
        source_vertex=source_vertex,
    )
    if report.changed:
        log.warning(
            "%s: clean_mesh merged %d duplicate vertices, dropped %d degenerate faces, "
            "%d duplicate faces and %d unreferenced vertices, split %d non-manifold vertex "
            "copies off (%d -> %d vertices, %d -> %d faces)",
            source,
            merged,
            degenerate,
            duplicate,
            unreferenced,
            split,
            n,
            used_idx.size + split,
            m,
            f.shape[0],
        )
    return v[used_idx if source_vertex is None else source_vertex], out_faces, report
