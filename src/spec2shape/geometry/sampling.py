"""Point sampling on triangle meshes and fixed vertex subsets.

All samplers are deterministic given ``seed`` (``numpy.random.default_rng`` semantics: an
int, a ``SeedSequence`` or a ``Generator``).
"""

from __future__ import annotations

import numpy as np
import trimesh

from spec2shape.errors import InputError
from spec2shape.geometry.checks import validate_mesh

__all__ = ["sample_surface", "sample_surface_nonuniform", "vertex_subset"]


def _check_count(n, name: str = "n") -> int:
    if int(n) != n or n < 1:
        raise InputError(f"{name} must be a positive integer, got {n!r}.")
    return int(n)


def sample_surface(vertices, faces, n: int, seed=None) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform random points on a triangle mesh.

    A face is drawn with probability proportional to its area, then a point uniformly inside
    it (``trimesh.sample.sample_surface``), i.e. i.i.d. samples of the uniform distribution
    on the surface.

    Parameters
    ----------
    vertices : array_like, float, shape (nv, 3)
    faces : array_like, int, shape (m, 3)
    n : int
        Number of points.
    seed : int, Generator or None

    Returns
    -------
    points : ndarray, float64, shape (n, 3)
    face_index : ndarray, int64, shape (n,)
        Face holding each point.
    """
    n = _check_count(n)
    v, f = validate_mesh(vertices, faces, source="sample_surface", dim=(3,))
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    points, face_index = trimesh.sample.sample_surface(mesh, n, seed=np.random.default_rng(seed))
    return np.asarray(points, dtype=np.float64), np.asarray(face_index, dtype=np.int64)


def sample_surface_nonuniform(
    vertices,
    faces,
    n: int,
    seed=None,
    strength: float = 3.0,
    direction=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Random surface points whose density varies smoothly along a random direction.

    The density with respect to surface area is

        rho(x) ∝ exp(strength * (<x, u> - t_min) / (t_max - t_min)),

    where ``u`` is a unit direction (uniform on the sphere, drawn from ``seed``, unless
    ``direction`` is given) and ``[t_min, t_max]`` is the range of ``<v, u>`` over the mesh
    vertices. The densest end of the shape is thus ``exp(strength)`` times denser than the
    sparsest, independently of the shape's size. This is the "randomized non-uniform"
    sampling of the point-cloud experiment: a new ``u`` per seed.

    Sampling is exact rejection sampling: area-uniform proposals are kept with probability
    ``rho(x) / rho_max``, where ``rho_max = exp(strength)`` bounds ``rho`` on every
    triangle because a linear function is maximal at a vertex. The expected acceptance
    rate is at least ``(1 - exp(-strength)) / strength``.

    Parameters
    ----------
    vertices : array_like, float, shape (nv, 3)
    faces : array_like, int, shape (m, 3)
    n : int
    seed : int, Generator or None
    strength : float
        Log of the max/min density ratio; ``0`` gives area-uniform sampling.
    direction : array_like, shape (3,), optional
        Fixed gradient direction ``u`` (normalised here) instead of a random one.

    Returns
    -------
    points : ndarray, float64, shape (n, 3)
    face_index : ndarray, int64, shape (n,)
    """
    n = _check_count(n)
    if not np.isfinite(strength) or strength < 0:
        raise InputError(f"strength must be a finite number >= 0, got {strength!r}.")
    v, f = validate_mesh(vertices, faces, source="sample_surface_nonuniform", dim=(3,))
    rng = np.random.default_rng(seed)
    if direction is None:
        u = rng.standard_normal(3)
    else:
        u = np.asarray(direction, dtype=np.float64).reshape(3)
    norm = np.linalg.norm(u)
    if not norm > 0:
        raise InputError(f"direction must be a non-zero 3-vector, got {direction!r}.")
    u = u / norm
    t = v @ u
    t_min, span = t.min(), np.ptp(t)
    if span <= 0:
        raise InputError("sample_surface_nonuniform: the mesh has zero extent along u.")

    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    kept_pts, kept_faces, n_kept = [], [], 0
    # Batch size: enough proposals for the remaining count at the guaranteed acceptance.
    accept = 1.0 if strength == 0 else (1.0 - np.exp(-strength)) / strength
    while n_kept < n:
        m = int(np.ceil(1.1 * (n - n_kept) / accept)) + 16
        pts, fi = trimesh.sample.sample_surface(mesh, m, seed=rng)
        # rho(x) / rho_max = exp(strength * (s - 1)), s in [0, 1].
        s = (pts @ u - t_min) / span
        ok = rng.random(m) < np.exp(strength * (s - 1.0))
        kept_pts.append(pts[ok])
        kept_faces.append(fi[ok])
        n_kept += int(ok.sum())
    points = np.concatenate(kept_pts)[:n]
    face_index = np.concatenate(kept_faces)[:n]
    return points.astype(np.float64, copy=False), face_index.astype(np.int64, copy=False)


def vertex_subset(n_vertices: int, fraction: float = 0.2, seed=None) -> np.ndarray:
    """A fixed random subset of vertex indices (the paper's PointNet inputs use ~20%).

    Parameters
    ----------
    n_vertices : int
    fraction : float
        In ``(0, 1]``; the subset has ``max(1, round(fraction * n_vertices))`` indices.
    seed : int, Generator or None
        Same seed, same subset.

    Returns
    -------
    ndarray, int64, shape (k,)
        Sorted, unique indices in ``[0, n_vertices)``.
    """
    n_vertices = _check_count(n_vertices, "n_vertices")
    if not 0 < fraction <= 1:
        raise InputError(f"fraction must be in (0, 1], got {fraction!r}.")
    k = max(1, round(fraction * n_vertices))
    idx = np.random.default_rng(seed).choice(n_vertices, size=k, replace=False)
    return np.sort(idx).astype(np.int64)
