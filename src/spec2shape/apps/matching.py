"""Matching from spectrum: correspondences through the decoder's ordered output.

Two shapes A, B of any connectivity are each reduced to their spectra and decoded,
``Â = D(π(λ_A))``, ``B̂ = D(π(λ_B))``; both decoded shapes share the training
connectivity, vertex ``t`` of one corresponds to vertex ``t`` of the other. The decoded shape
lies close to its input, so nearest neighbours carry the correspondence over:

* **sparse** (meshes): for every template vertex ``t`` the pair (nearest vertex of A to
  ``Â_t``, nearest vertex of B to ``B̂_t``);
* **dense, point clouds**: ``T(a) = NN_B(B̂[NN_Â(a)])`` — through the template;
* **dense, meshes**: a functional map (Ovsjanikov et al. 2012) fitted to the sparse pairs
  and refined by ZoomOut (Melzi et al. 2019). With ``Φ_A``, ``Φ_B`` the first Laplace–Beltrami
  eigenfunctions (P1 FEM, ``Φᵀ M Φ = I``) and ``T: A → B`` a point map, the map's functional
  representation is ``C = Φ_Aᵀ M_A Φ_B[T]`` (``Φ_A C ≈ Φ_B[T]``), and conversely
  ``T(a) = NN over the rows of Φ_B of Φ_A[a] C``. The initial ``C`` (size ``k0``) is the least
  squares solution of ``Φ_A[a_t] C = Φ_B[b_t]`` over the sparse pairs; ZoomOut then
  alternates "C → T" and "T → C" while growing the basis from ``k0`` to ``k1``, which
  removes the noise of the sparse pairs and recovers a smooth dense map.

ZoomOut and the map conversions are pyFM's (PyPI ``pyfmaps``, Robin Magnet's maintained
functional-maps package), the initial fit and the eigenbases ours. Labels or texture move
through any point map by indexing: ``labels_B = labels_A[T_BA]`` with ``T_BA`` the map from B to A.

Baseline (the paper's): rigid ICP, 100 iterations (``trimesh.registration.icp``: nearest
neighbours + Kabsch), then nearest neighbours from the aligned A to B.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import cKDTree

from spec2shape.apps.shape_from_spectrum import decode_spectrum
from spec2shape.errors import InputError
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import fem_matrices

log = logging.getLogger(__name__)

__all__ = [
    "eigenbasis",
    "icp_match",
    "match_from_spectrum",
    "fmap_from_pairs",
    "sparse_correspondence",
    "template_map",
]


def _nn(reference: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index of the nearest row of ``reference`` for every row of ``query``."""
    return cKDTree(np.asarray(reference, dtype=np.float64)).query(np.asarray(query))[1]


def sparse_correspondence(vertices_a, decoded_a, vertices_b, decoded_b) -> np.ndarray:
    """``(n_template, 2)`` pairs (a_t, b_t): nearest input vertices of the decoded vertex t."""
    return np.stack([_nn(vertices_a, decoded_a), _nn(vertices_b, decoded_b)], axis=1)


def template_map(vertices_a, decoded_a, vertices_b, decoded_b) -> np.ndarray:
    """Dense point map A → B through the template: ``T(a) = NN_B(B̂[NN_Â(a)])``, (n_A,)."""
    return _nn(vertices_b, np.asarray(decoded_b)[_nn(decoded_a, vertices_a)])


def eigenbasis(vertices, faces, k: int) -> tuple[np.ndarray, np.ndarray, object]:
    """First ``k`` eigenpairs (λ0 = 0 included) of the P1 Laplacian and the mass matrix.

    Returns ``(evals (k,), evecs (n, k) with Φᵀ M Φ = I, M (n, n) sparse)``.
    """
    K, M = fem_matrices(vertices, faces, order=1)
    evals, evecs = smallest_eigenpairs(K, M, int(k))
    return evals, evecs, M


def fmap_from_pairs(pairs, evecs_a, evecs_b, k0: int) -> np.ndarray:
    """Least-squares ``C`` with ``Φ_A[a_t, :k0] C ≈ Φ_B[b_t, :k0]`` over the pairs."""
    pairs = np.asarray(pairs)
    if len(pairs) < k0:
        raise InputError(f"{len(pairs)} sparse pairs cannot fix a {k0}×{k0} functional map.")
    C, *_ = np.linalg.lstsq(evecs_a[pairs[:, 0], :k0], evecs_b[pairs[:, 1], :k0], rcond=None)
    return C


def match_from_spectrum(
    model,
    vertices_a,
    evals_a,
    vertices_b,
    evals_b,
    faces_a=None,
    faces_b=None,
    k0: int = 20,
    k1: int = 60,
) -> dict:
    """Dense point map A → B from the two shapes' spectra.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode)
    vertices_a, vertices_b : (n_A, 3), (n_B, 3)
        The inputs (mesh vertices or points), any connectivity and order.
    evals_a, evals_b : (k,)
        Their spectra (for point clouds, e.g. ρ(E(X)) of a PointNet model).
    faces_a, faces_b : (m, 3) int, optional
        Given both: mesh mode (functional map + ZoomOut); else point-cloud mode (through
        the template).
    k0, k1 : int
        Initial and final functional-map sizes.

    Returns
    -------
    dict with ``p2p`` (n_A,) indices into B, ``decoded_a``, ``decoded_b`` (n, 3), ``pairs``
    (n, 2) the sparse correspondence, ``template_p2p`` the map through the template, and
    in mesh mode ``C`` the final functional map.
    """
    decoded = decode_spectrum(model, np.stack([evals_a, evals_b]))
    va, vb = np.asarray(vertices_a, np.float64), np.asarray(vertices_b, np.float64)
    out = {
        "decoded_a": decoded[0],
        "decoded_b": decoded[1],
        "pairs": sparse_correspondence(va, decoded[0], vb, decoded[1]),
        "template_p2p": template_map(va, decoded[0], vb, decoded[1]),
    }
    if faces_a is None or faces_b is None:
        out["p2p"] = out["template_p2p"]
        return out
    k1 = int(min(k1, len(va) - 1, len(vb) - 1))
    _, phi_a, mass_a = eigenbasis(va, faces_a, k1)
    _, phi_b, _ = eigenbasis(vb, faces_b, k1)
    try:
        from pyFM.refine.zoomout import zoomout_refine
    except ImportError as err:
        raise ImportError(
            "dense mesh matching needs pyFM: pip install 'spec2shape[apps]' (PyPI pyfmaps)."
        ) from err
    k0 = min(k0, k1)
    C0 = fmap_from_pairs(out["pairs"], phi_a, phi_b, k0)
    # pyFM's convention: FM_12 (k2, k1) pushes functions of shape 1 (= B) to shape 2 (= A)
    # and its point maps go from 2 to 1, i.e. C above and T: A → B.
    out["C"], out["p2p"] = zoomout_refine(
        C0, phi_b, phi_a, nit=k1 - k0, step=1, A2=mass_a, return_p2p=True, n_jobs=1
    )
    return out


def icp_match(vertices_a, vertices_b, iterations: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Rigid ICP of A onto B (``iterations`` steps), then nearest neighbours.

    Returns ``(p2p (n_A,) indices into B, (4, 4) homogeneous transform of A)``.
    """
    import trimesh

    va, vb = np.asarray(vertices_a, np.float64), np.asarray(vertices_b, np.float64)
    for name, x in (("A", va), ("B", vb)):
        if x.ndim != 2 or x.shape[1] != 3 or len(x) < 3 or not np.isfinite(x).all():
            raise InputError(f"ICP: shape {name} must be (n >= 3, 3) finite points, got {x.shape}.")
    # threshold=-inf: exactly `iterations` steps (trimesh stops early on a cost plateau).
    matrix, aligned, _ = trimesh.registration.icp(
        va, vb, max_iterations=int(iterations), threshold=-np.inf, reflection=False, scale=False
    )
    return _nn(vb, aligned), matrix
