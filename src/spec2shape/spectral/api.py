"""Laplace–Beltrami spectrum of a triangle mesh (the quantity spec2shape learns from)."""

from __future__ import annotations

import logging

import numpy as np

from spec2shape.errors import InputError
from spec2shape.geometry.checks import (
    DisconnectedMeshError,
    check_manifold,
    coincident_vertices,
    connected_components,
    largest_component,
    pinch_note,
    seam_note,
    validate_mesh,
)
from spec2shape.spectral.boundary import check_boundary, pencil_eigenpairs
from spec2shape.spectral.fem import fem_matrices

__all__ = ["mesh_spectrum"]

logger = logging.getLogger(__name__)

NORMALIZATIONS = ("none", "area")
COMPONENT_POLICIES = ("error", "largest")


def _list(idx: np.ndarray, limit: int = 10) -> str:
    shown = ", ".join(str(int(i)) for i in idx[:limit])
    return f"[{shown}{', ...' if idx.size > limit else ''}]"


def mesh_spectrum(
    vertices,
    faces,
    k: int = 30,
    order: int = 3,
    return_vectors: bool = False,
    normalize: str = "none",
    component: str = "error",
    boundary: str = "neumann",
    source: str = "mesh_spectrum",
):
    """First ``k`` Laplace–Beltrami eigenvalues of a triangle mesh.

    Solves ``K φ = λ M φ`` for Lagrange elements of degree ``order`` on the flat triangles
    (:func:`spec2shape.spectral.fem.fem_matrices`) by shift-invert Lanczos
    (:func:`spec2shape.spectral.eigs.smallest_eigenpairs`). With ``boundary="neumann"``
    (natural conditions on boundary edges, and the only spectrum of a closed mesh) the
    constant mode ``λ0 = 0`` is excluded; with ``"dirichlet"`` the nodes of boundary edges
    are removed and ``λ1 > 0`` is the first eigenvalue
    (:mod:`spec2shape.spectral.boundary`).

    Parameters
    ----------
    vertices : array_like, float, shape (n, d), d ∈ {2, 3}
        Vertex positions (length unit L). A planar mesh (d = 2) gives the spectrum of the
        domain.
    faces : array_like, int, shape (m, 3)
        Triangles of a 2-manifold (possibly with boundary): no duplicated faces, at most two
        faces per edge, one fan of faces around every vertex; every vertex must belong to at
        least one face.
    k : int
        Number of eigenvalues; needs ``k + 1 ≤`` the number of FEM degrees of freedom.
    order : {1, 2, 3}
        Element degree; 3 (cubic, as in the paper) is accurate to ~1e-3 relative on curved
        surfaces of a few thousand vertices, where linear elements are off by ~1e-2.
    return_vectors : bool
        Also return the eigenfunctions at the vertices.
    normalize : {"none", "area"}
        ``"none"``: eigenvalues in units 1/L². ``"area"``: ShapeDNA-style scale-invariant
        ``λ · A`` with ``A`` the total area (dimensionless); also partly cancels the
        area deficit of flat triangles on curved surfaces.
    component : {"error", "largest"}
        A mesh with more than one connected component has one zero eigenvalue per
        component; ``"error"`` raises, ``"largest"`` keeps the component with most vertices
        (logged as a warning, with the count of coincident vertices when a duplicated seam
        may have split the surface).
    source : str
        The mesh's name (its file) in error messages and warnings.

    Returns
    -------
    evals : ndarray, float64, shape (k,)
        ``λ1 ≤ … ≤ λk``: the smallest non-zero (Neumann) or smallest (Dirichlet)
        eigenvalues; tiny negative round-off values are clipped to 0.
    evecs : ndarray, float64, shape (n, k)
        Only with ``return_vectors``: eigenfunction values at the input vertices, normalised
        so that ``φ_iᵀ M φ_j = δ_ij`` in the full FEM space (before ``normalize``), zero on
        the boundary with ``"dirichlet"``. With
        ``component="largest"`` the rows of dropped vertices are NaN.

    Raises
    ------
    ValueError
        Invalid mesh (see :func:`spec2shape.geometry.checks.validate_mesh`), duplicated
        faces or non-manifold edges and vertices (see
        :func:`spec2shape.geometry.checks.check_manifold`; ``geometry.io.clean_mesh`` removes
        duplicates and, with ``split_nonmanifold=True``, cuts the mesh apart there), vertices
        used by no face, several connected components (with ``component="error"``), bad
        options, ``boundary="dirichlet"`` on a closed mesh, or ``k`` too large for the
        discretisation.
    """
    if normalize not in NORMALIZATIONS:
        raise InputError(f"normalize must be one of {NORMALIZATIONS}, got {normalize!r}.")
    if component not in COMPONENT_POLICIES:
        raise InputError(f"component must be one of {COMPONENT_POLICIES}, got {component!r}.")
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"k must be a positive integer, got {k!r}.")
    check_boundary(boundary, "mesh_spectrum")
    v, f = validate_mesh(vertices, faces, source=source)
    check_manifold(f, source=source)
    n_in = v.shape[0]

    if component == "largest":
        n_comp, _ = connected_components(f, n_in)
        v_all = v
        v, f, kept = largest_component(v, f)
        if kept.size < n_in:
            # Dropping pieces changes the spectrum: never silently (a split seam is welded).
            logger.warning(
                "%s: the mesh has %d connected components; kept the largest, %d of %d vertices.%s",
                source,
                n_comp,
                kept.size,
                n_in,
                seam_note(coincident_vertices(v_all)),
            )
    else:
        unused = np.setdiff1d(np.arange(n_in), f.ravel())
        if unused.size:
            raise InputError(
                f"{source}: {unused.size} vertices are used by no face, indices "
                f"{_list(unused)}; remove them (geometry.io.clean_mesh; src/spectrum.py --weld) or "
                "pass component='largest' (src/spectrum.py --component largest)."
            )
        n_comp, _ = connected_components(f, n_in)
        if n_comp > 1:
            n_coincident = coincident_vertices(v)
            raise DisconnectedMeshError(
                f"{source}: the mesh has {n_comp} connected components, so its spectrum "
                f"starts with {n_comp} zero eigenvalues.{seam_note(n_coincident)} Otherwise "
                "pass component='largest' to keep the largest one, or compute each component "
                "separately.",
                n_comp,
                n_coincident,
            )
        kept = None

    pinched = pinch_note(v, source)  # within one surface (a split seam is refused above)
    if pinched:
        logger.warning("%s", pinched)
    K, M = fem_matrices(v, f, order=order)
    evals, evecs = pencil_eigenpairs(K, M, k, f, v.shape[0], order, boundary, where=source)
    evals = np.maximum(evals, 0.0)
    if normalize == "area":
        # 1ᵀ M 1 = ∫ 1 dA is the exact total area of the flat triangles.
        evals = evals * float(M.sum())
    if not return_vectors:
        return evals
    vecs = evecs[: v.shape[0]]
    if kept is not None and kept.size < n_in:
        full = np.full((n_in, k), np.nan)
        full[kept] = vecs
        vecs = full
    return evals, vecs
