"""Dirichlet and Neumann spectra against analytic values, with convergence orders.

Measured (this file's meshes; relative errors, max over the compared eigenvalues):
- rectangle 1 × 0.75, structured grid h = a/(4n), λ1..λ6: P1 (n = 8, 16, 32) Dirichlet
  1.9e-2, 4.8e-3, 1.2e-3 (order 1.99, 2.00), Neumann 6.6e-3, 1.7e-3, 4.1e-4; P3 (n = 2, 4, 8)
  Dirichlet 2.7e-4, 4.4e-6, 6.9e-8 (order 5.93, 5.99), Neumann 1.2e-5, 1.9e-7, 3.0e-9 (5.96,
  5.99): the textbook O(h^{2p}).
- unit disk as a regular N-gon, P3 Dirichlet λ1..λ10 vs j_{m,n}²: 6.4e-3, 1.6e-3, 4.0e-4,
  1.0e-4 for N = 32, 64, 128, 256, i.e. the polygon's area deficit (2π²/3)/N², always above
  the disk's values (domain monotonicity) and below 1/cos²(π/N) (the inscribed disk's).
- unit hemisphere (a triangulated disk mapped onto it), P3, λ1..λ9: Dirichlet 5.9e-2, 1.4e-2,
  3.5e-3 for 44, 151, 581 vertices, Neumann 6.0e-2, 1.4e-2, 3.3e-3: O(h²), the flat
  triangles' geometric error, whatever the element degree.
"""

import logging

import numpy as np
import pytest
import torch
import trimesh
from scipy.special import jn_zeros

from spec2shape.spectral.api import mesh_spectrum
from spec2shape.spectral.autograd import fem_eigenvalues
from spec2shape.spectral.boundary import boundary_dofs, pencil_eigenpairs
from spec2shape.spectral.fem import fem_matrices, lagrange_nodes
from spec2shape.spectral.planar import planar_spectrum, triangulate_polygon
from test_mesh_spectrum import grid
from test_spectral_autograd import bumpy_patch

WIDTH, HEIGHT = 1.0, 0.75


def rectangle_evals(k: int, boundary: str) -> np.ndarray:
    """π²(m²/a² + n²/b²): m, n ≥ 1 (Dirichlet) or ≥ 0 without (0, 0) (Neumann)."""
    lo = 1 if boundary == "dirichlet" else 0
    m = np.arange(lo, 40)
    vals = np.sort(((m[:, None] / WIDTH) ** 2 + (m[None, :] / HEIGHT) ** 2).ravel())
    return np.pi**2 * (vals[:k] if boundary == "dirichlet" else vals[1 : k + 1])


def disk_dirichlet_evals(k: int) -> np.ndarray:
    """Unit disk, Dirichlet: j_{m,s}², multiplicity 1 for m = 0 and 2 for m ≥ 1."""
    vals = list(jn_zeros(0, 10) ** 2)
    for m in range(1, 20):
        vals += 2 * list(jn_zeros(m, 10) ** 2)
    return np.sort(vals)[:k]


def regular_polygon(n: int) -> np.ndarray:
    theta = 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(theta), np.sin(theta)])


def hemisphere(n_boundary: int):
    """Unit upper hemisphere: a quality disk triangulation mapped by θ = r π/2 (polar angle).

    The boundary polygon lands on the equator, so it is the hemisphere's boundary exactly.
    """
    v, f = triangulate_polygon(regular_polygon(n_boundary), max_area=6 * np.pi / n_boundary**2)
    r, phi = np.linalg.norm(v, axis=1), np.arctan2(v[:, 1], v[:, 0])
    theta = r * np.pi / 2
    return np.c_[np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], f


def errors(order, ns, boundary, k=6):
    out = []
    for n in ns:
        v, f = grid(4 * n + 1, 3 * n + 1, WIDTH, HEIGHT)
        evals = mesh_spectrum(v, f, k=k, order=order, boundary=boundary)
        out.append(np.max(np.abs(evals / rectangle_evals(k, boundary) - 1)))
    return np.array(out)


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
@pytest.mark.parametrize(("order", "ns", "tol"), [(1, (8, 16, 32), 2.5e-2), (3, (2, 4, 8), 5e-4)])
def test_rectangle_convergence_orders(boundary, order, ns, tol):
    err = errors(order, ns, boundary)
    assert err[0] < tol
    rates = np.log2(err[:-1] / err[1:])
    # Eigenvalue error O(h^{2p}) for Lagrange P_p on a polygonal domain.
    assert np.all(rates > 2 * order - 0.15), rates
    assert np.all(rates < 2 * order + 0.3), rates


def test_dirichlet_first_eigenvalue_is_positive_and_neumann_drops_zero():
    v, f = grid(9, 7, WIDTH, HEIGHT)
    d = mesh_spectrum(v, f, k=3, order=3, boundary="dirichlet")
    n = mesh_spectrum(v, f, k=3, order=3, boundary="neumann")
    np.testing.assert_allclose(d[0], np.pi**2 * (1 / WIDTH**2 + 1 / HEIGHT**2), rtol=1e-4)
    np.testing.assert_allclose(n[0], (np.pi / WIDTH) ** 2, rtol=1e-4)
    # Conforming Galerkin: discrete Dirichlet eigenvalues are upper bounds (min–max).
    assert np.all(d >= rectangle_evals(3, "dirichlet"))


def test_unit_disk_dirichlet_boundary_error_is_bounded():
    ref = disk_dirichlet_evals(10)
    rel = []
    for n in (32, 64, 128):
        evals = planar_spectrum(
            regular_polygon(n), k=10, order=3, max_area=np.pi / 400, boundary="dirichlet"
        )
        r = evals / ref - 1
        # The N-gon lies between the disk of radius cos(π/N) and the unit disk; Dirichlet
        # eigenvalues decrease as the domain grows (and FEM only adds to them).
        assert np.all(r > 0)
        assert np.all(r < 1 / np.cos(np.pi / n) ** 2 - 1)
        rel.append(r.max())
    rates = np.log2(np.array(rel[:-1]) / rel[1:])
    assert np.all(np.abs(rates - 2) < 0.1), rates


def test_hemisphere_dirichlet_and_neumann():
    l = np.arange(1, 6)
    # Harmonics Y_l^m vanish on the equator iff l + m is odd (l of them), are even across it
    # iff l + m is even (l + 1 of them, with the constant for l = 0).
    dirichlet = np.repeat(l * (l + 1), l)[:9].astype(float)
    neumann = np.repeat(l * (l + 1), l + 1)[:9].astype(float)
    err = {"dirichlet": [], "neumann": []}
    for n in (16, 32, 64):
        v, f = hemisphere(n)
        for bc, ref in (("dirichlet", dirichlet), ("neumann", neumann)):
            evals = mesh_spectrum(v, f, k=9, order=3, boundary=bc)
            err[bc].append(np.max(np.abs(evals / ref - 1)))
    for bc, e in err.items():
        assert e[-1] < 5e-3, (bc, e)
        rates = np.log2(np.array(e[:-1]) / e[1:])
        assert np.all(rates > 1.8), (bc, rates)  # flat triangles: geometric O(h²)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_boundary_dofs_are_the_nodes_on_boundary_edges(order):
    v, f = grid(4, 3)
    nodes = lagrange_nodes(v, f, order=order)
    fixed = boundary_dofs(f, v.shape[0], order)
    x, y = nodes[:, 0], nodes[:, 1]
    on_edge = np.isclose(x, 0) | np.isclose(x, 1) | np.isclose(y, 0) | np.isclose(y, 1)
    np.testing.assert_array_equal(fixed, np.flatnonzero(on_edge))
    # Rectangle perimeter: 2·(3 + 2) segments of the grid, `order` nodes per segment.
    assert fixed.size == 10 * order


def test_closed_mesh_dirichlet_and_bad_boundary_are_errors():
    s = trimesh.creation.icosphere(1)
    with pytest.raises(ValueError, match="boundary='dirichlet' needs a mesh with a boundary"):
        mesh_spectrum(s.vertices, s.faces, k=3, boundary="dirichlet")
    v, f = grid(4, 4)
    with pytest.raises(ValueError, match=r"boundary must be one of .*'robin'"):
        mesh_spectrum(v, f, k=3, boundary="robin")
    with pytest.raises(ValueError, match=r"planar_spectrum: boundary must be one of"):
        planar_spectrum(regular_polygon(8), k=3, boundary="Dirichlet")
    with pytest.raises(ValueError, match="fem_eigenvalues: boundary must be one of"):
        fem_eigenvalues(torch.tensor(v), f, 3, boundary="free")
    # 4 × 4 grid, P1: 4 interior nodes.
    with pytest.raises(ValueError, match=r"k=5 is too large.*keeps 4 interior"):
        mesh_spectrum(v, f, k=5, order=1, boundary="dirichlet")


@pytest.mark.parametrize("order", [1, 3])
def test_dirichlet_gradcheck(order):
    v, f = bumpy_patch(5 if order == 1 else 4)
    x = torch.tensor(v, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda x: fem_eigenvalues(x, f, 4, order=order, boundary="dirichlet"),
        (x,),
        eps=1e-6,
        atol=1e-6,
        rtol=1e-4,
    )


def test_dirichlet_autograd_matches_mesh_spectrum_in_the_plane():
    v, f = grid(7, 6, WIDTH, HEIGHT)
    lam = fem_eigenvalues(torch.tensor(v), f, 5, order=2, boundary="dirichlet")
    np.testing.assert_allclose(
        lam.numpy(), mesh_spectrum(v, f, k=5, order=2, boundary="dirichlet"), rtol=1e-10
    )


def test_dirichlet_eigenvectors_vanish_on_the_boundary_and_are_m_orthonormal():
    v, f = grid(6, 5)
    K, M = fem_matrices(v, f, order=2)
    evals, evecs = pencil_eigenpairs(K, M, 4, f, v.shape[0], 2, "dirichlet")
    fixed = boundary_dofs(f, v.shape[0], 2)
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    assert np.all(evecs[fixed] == 0)
    np.testing.assert_allclose(evecs.T @ M @ evecs, np.eye(4), atol=1e-10)
    # The eigen-equation holds on the free rows (boundary rows carry the reaction).
    np.testing.assert_allclose(
        (K @ evecs)[free], (M @ evecs)[free] * evals, atol=1e-8 * evals.max()
    )


def test_loose_tolerance_keeps_the_block_method_on_large_pencils(caplog):
    # P3 on a 642-vertex sphere: 5762 DOFs ≥ BLOCK_MIN_DOFS. Before the fix, tol=1e-6 let the
    # block iteration stop early, its final backward-error check failed and the solve fell
    # back to ARPACK (4x slower).
    s = trimesh.creation.icosphere(3)
    x = torch.tensor(np.asarray(s.vertices))
    with caplog.at_level(logging.WARNING, logger="spec2shape.spectral.eigs"):
        loose = fem_eigenvalues(x, s.faces, 10, order=3, tol=1e-6)
    assert not [r for r in caplog.records if "falling back to ARPACK" in r.getMessage()]
    exact = fem_eigenvalues(x, s.faces, 10, order=3)
    np.testing.assert_allclose(loose.numpy(), exact.numpy(), rtol=1e-10)
