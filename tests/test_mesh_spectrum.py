"""mesh_spectrum against analytic spectra, invariances, LaPy, and input validation."""

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg
import trimesh

from helpers.spectra import sphere_eigenvalues
from spec2shape.spectral.api import mesh_spectrum
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import fem_matrices


def rectangle_eigenvalues(k, width, height):
    """Neumann λ1..λk of [0, W] x [0, H]: π² ((m/W)² + (n/H)²), m, n ≥ 0."""
    vals = [(m / width) ** 2 + (n / height) ** 2 for m in range(60) for n in range(60)]
    return np.pi**2 * np.sort(vals)[1 : k + 1]


def grid(nx, ny, width=1.0, height=1.0):
    """Structured triangulation of [0, W] x [0, H] with nx x ny vertices."""
    x, y = np.meshgrid(np.linspace(0, width, nx), np.linspace(0, height, ny))
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return np.c_[x.ravel(), y.ravel()], np.r_[np.c_[a, b, c], np.c_[a, c, d]]


def max_rel(a, b):
    return float(np.max(np.abs(a / b - 1)))


@pytest.fixture(scope="module")
def icosphere4():
    mesh = trimesh.creation.icosphere(subdivisions=4)
    assert len(mesh.vertices) == 2562
    return mesh.vertices, mesh.faces


@pytest.fixture(scope="module")
def small_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    return mesh.vertices, mesh.faces


def test_unit_sphere_accuracy(icosphere4):
    v, f = icosphere4
    exact = sphere_eigenvalues(30)
    ev1 = mesh_spectrum(v, f, k=30, order=1)
    ev3 = mesh_spectrum(v, f, k=30, order=3)
    # normalize="area" multiplies by the mesh area (tested below on a smaller sphere)
    area = trimesh.Trimesh(v, f, process=False).area
    err1, err3 = max_rel(ev1, exact), max_rel(ev3, exact)
    err3_area = max_rel(ev3 * area, exact * 4 * np.pi)
    # measured: P1 1.17e-2, P3 1.218e-3, P3 + area 2.91e-5
    assert err3 <= 1.3e-3
    assert err1 >= 5 * err3
    assert err3_area <= 6e-5
    assert ev3.dtype == np.float64 and ev3.shape == (30,) and (np.diff(ev3) >= 0).all()


def test_unit_square_neumann():
    v, f = grid(51, 51)
    ev = mesh_spectrum(v, f, k=30, order=3)
    # measured 3.7e-8
    assert max_rel(ev, rectangle_eigenvalues(30, 1.0, 1.0)) <= 1e-7


def test_area_normalisation_and_scaling(small_sphere):
    v, f = small_sphere
    ev = mesh_spectrum(v, f, k=20)
    area = trimesh.Trimesh(v, f, process=False).area
    np.testing.assert_allclose(mesh_spectrum(v, f, k=20, normalize="area"), ev * area, rtol=1e-12)
    for s in (0.01, 3.0):
        np.testing.assert_allclose(mesh_spectrum(s * v, f, k=20), ev / s**2, rtol=1e-10)
        np.testing.assert_allclose(
            mesh_spectrum(s * v, f, k=20, normalize="area"), ev * area, rtol=1e-10
        )


def test_rigid_motion_and_relabelling_invariance(small_sphere):
    v, f = small_sphere
    ev = mesh_spectrum(v, f, k=25)
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # rotation or reflection
    moved = v @ q.T + rng.normal(size=3) * 10
    np.testing.assert_allclose(mesh_spectrum(moved, f, k=25), ev, rtol=1e-10)
    # renumber vertices, reorder faces and flip some orientations
    perm = rng.permutation(len(v))
    inv = np.argsort(perm)
    f2 = inv[f][rng.permutation(len(f))]
    flip = rng.random(len(f2)) < 0.5
    f2[flip] = f2[flip][:, ::-1]
    np.testing.assert_allclose(mesh_spectrum(v[perm], f2, k=25), ev, rtol=1e-10)


def test_isometric_rolling_keeps_spectrum():
    """A 3 x 1 sheet rolled onto a unit cylinder (over 3 radians, so it stays an isometric
    embedding of the rectangle) has the rectangle's spectrum up to the O(h²) chord error of
    flat triangles, which shrinks fourfold when h halves (measured 8.4e-4 → 2.1e-4)."""
    exact = rectangle_eigenvalues(20, 3.0, 1.0)
    errors = []
    for nx, ny in ((31, 11), (61, 21)):
        v, f = grid(nx, ny, 3.0, 1.0)
        rolled = np.c_[np.cos(v[:, 0]), np.sin(v[:, 0]), v[:, 1]]
        assert max_rel(mesh_spectrum(v, f, k=20), exact) <= 1e-5
        errors.append(max_rel(mesh_spectrum(rolled, f, k=20), exact))
    assert errors[0] <= 1.5e-3
    assert 3.0 <= errors[0] / errors[1] <= 5.0


def test_order1_equals_lapy(small_sphere):
    """LaPy's linear FEM (lump=False) is the same P1 discretisation. The meshes are jittered
    so that no eigenvalue is repeated: on exactly symmetric meshes LaPy's single ARPACK pass
    can miss a copy of a repeated eigenvalue, which would make the reference wrong."""
    lapy = pytest.importorskip("lapy")
    rng = np.random.default_rng(7)
    v_s, f_s = small_sphere
    v_s = v_s * rng.uniform(0.95, 1.05, (len(v_s), 1))
    v_g, f_g = grid(12, 9, 2.0, 1.0)
    inner = (v_g[:, 0] > 0) & (v_g[:, 0] < 2) & (v_g[:, 1] > 0) & (v_g[:, 1] < 1)
    v_g[inner] += rng.uniform(-0.03, 0.03, (inner.sum(), 2))
    for v, f in ((v_s, f_s), (v_g, f_g)):
        v3 = np.c_[v, np.zeros(len(v))] if v.shape[1] == 2 else v
        solver = lapy.Solver(lapy.TriaMesh(v3, f), lump=False)
        K, M = fem_matrices(v, f, order=1)
        assert abs(K - solver.stiffness).max() <= 1e-12 * abs(K).max()
        assert abs(M - solver.mass).max() <= 1e-12 * abs(M).max()
        ref, _ = solver.eigs(k=31)
        np.testing.assert_allclose(mesh_spectrum(v, f, k=30, order=1), ref[1:], rtol=1e-8)


def test_eigenvectors(small_sphere):
    v, f = small_sphere
    evals, vecs = mesh_spectrum(v, f, k=8, order=3, return_vectors=True)
    assert vecs.shape == (len(v), 8)
    # The l = 1 eigenspace of the sphere is spanned by the coordinate functions x, y, z.
    coef, *_ = np.linalg.lstsq(v, vecs[:, :3], rcond=None)
    resid = np.linalg.norm(v @ coef - vecs[:, :3]) / np.linalg.norm(vecs[:, :3])
    assert resid < 1e-3
    # P1: the vertex values are the whole eigenvector: M-orthonormal, K φ = λ M φ.
    evals1, vecs1 = mesh_spectrum(v, f, k=8, order=1, return_vectors=True)
    K, M = fem_matrices(v, f, order=1)
    np.testing.assert_allclose(vecs1.T @ M @ vecs1, np.eye(8), atol=1e-10)
    np.testing.assert_allclose(K @ vecs1, M @ vecs1 * evals1, atol=1e-8)


def test_smallest_eigenpairs_sparse_path_matches_dense():
    # Above the dense cutoff the Lanczos path runs; compare with LAPACK on the same pencil.
    v, f = grid(14, 14)
    K, M = fem_matrices(v, f, order=2)
    assert K.shape[0] > 600
    evals, evecs = smallest_eigenpairs(K, M, 12)
    dense = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:12]
    np.testing.assert_allclose(evals[1:], dense[1:], rtol=1e-10)
    assert abs(evals[0]) < 1e-10
    for backend in ("superlu",):
        ev_b, _ = smallest_eigenpairs(K, M, 12, backend=backend)
        np.testing.assert_allclose(ev_b[1:], dense[1:], rtol=1e-10)
    with pytest.raises(ValueError, match="n must be in"):
        smallest_eigenpairs(K, M, K.shape[0] + 1)
    with pytest.raises(ValueError, match="shift must be negative"):
        smallest_eigenpairs(K, M, 3, shift=0.1)
    with pytest.raises(ValueError, match="square of equal shape"):
        smallest_eigenpairs(K, sp.eye(3), 3)


def test_repeated_eigenvalues_are_not_missed():
    # P1 on a 642-vertex icosphere (sparse path): eigenvalues of multiplicity up to 5, where a
    # single Lanczos pass from a random start often drops a copy.
    mesh = trimesh.creation.icosphere(subdivisions=3)
    K, M = fem_matrices(mesh.vertices, mesh.faces, order=1)
    dense = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:31]
    for seed in range(4):
        evals, evecs = smallest_eigenpairs(K, M, 31, seed=seed)
        np.testing.assert_allclose(evals[1:], dense[1:], rtol=1e-9)
        np.testing.assert_allclose(evecs.T @ M @ evecs, np.eye(31), atol=1e-9)


def test_retry_on_no_convergence(monkeypatch):
    v, f = grid(14, 14)
    K, M = fem_matrices(v, f, order=2)
    real_eigsh = scipy.sparse.linalg.eigsh
    calls = []

    def flaky(*args, **kwargs):
        calls.append((kwargs["sigma"], kwargs["ncv"]))
        if len(calls) == 1:
            raise scipy.sparse.linalg.ArpackNoConvergence("no convergence", [], [])
        return real_eigsh(*args, **kwargs)

    monkeypatch.setattr(scipy.sparse.linalg, "eigsh", flaky)
    evals, _ = smallest_eigenpairs(K, M, 6, verify=False)
    assert len(calls) == 2
    assert calls[1][0] == pytest.approx(10 * calls[0][0]) and calls[1][1] == 2 * calls[0][1]
    dense = scipy.linalg.eigh(K.toarray(), M.toarray(), eigvals_only=True)[:6]
    np.testing.assert_allclose(evals[1:], dense[1:], rtol=1e-10)


def test_component_handling(small_sphere):
    v, f = small_sphere
    big = 2.0 * v + np.array([10.0, 0, 0])
    both_v = np.vstack([v, big])
    both_f = np.vstack([f, f + len(v)])
    with pytest.raises(ValueError, match="2 connected components"):
        mesh_spectrum(both_v, both_f, k=5)
    # Ties are broken towards the lower vertex indices, so make the far copy larger.
    extra = trimesh.creation.icosphere(subdivisions=3)
    v3 = np.vstack([v, extra.vertices * 2.0 + 10.0])
    f3 = np.vstack([f, extra.faces + len(v)])
    ev, vecs = mesh_spectrum(v3, f3, k=5, component="largest", return_vectors=True)
    np.testing.assert_allclose(ev, mesh_spectrum(extra.vertices * 2.0, extra.faces, k=5))
    assert np.isnan(vecs[: len(v)]).all() and np.isfinite(vecs[len(v) :]).all()


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda v, f: (np.where(np.arange(len(v))[:, None] == 5, np.nan, v), f), r"NaN.*\[5\]"),
        (lambda v, f: (v[:, :1], f), r"vertices must have shape \(n, d\)"),
        (lambda v, f: (v, f[:, :2]), r"faces must have shape \(m, 3\)"),
        (lambda v, f: (v, np.vstack([f, [[0, 1, len(v)]]])), r"outside \[0, 162\).*\[320\]"),
        (
            lambda v, f: (np.vstack([v, [[5.0, 5, 5]]]), f),
            r"1 vertices are used by no face.*\[162\]",
        ),
    ],
)
def test_invalid_meshes(small_sphere, mutate, match):
    v, f = small_sphere
    with pytest.raises(ValueError, match=match):
        mesh_spectrum(*mutate(v.copy(), f.copy()), k=5)


def test_degenerate_face_is_named():
    v, f = grid(4, 4)
    v[5] = (v[4] + v[6]) / 2  # vertex 5 onto the segment 4–6: faces through 4, 5, 6 collapse
    v = np.vstack([v, [[0.5, 0.5]]])
    f = np.vstack([f, [[4, 5, 6]]])  # face 18: collinear
    with pytest.raises(ValueError, match=r"degenerate .*face indices \[.*18.*\]"):
        mesh_spectrum(v[:-1], f, k=3)


def test_bad_options_and_too_many_eigenvalues():
    v, f = grid(3, 3)  # 9 vertices, 16 edges, 8 faces → P1: 9, P3: 9 + 32 + 8 = 49 DOFs
    with pytest.raises(ValueError, match=r"k=9 is too large.*9 degrees of freedom.*k=8"):
        mesh_spectrum(v, f, k=9, order=1)
    assert mesh_spectrum(v, f, k=48, order=3).shape == (48,)
    with pytest.raises(ValueError, match="49 degrees of freedom"):
        mesh_spectrum(v, f, k=49, order=3)
    for kwargs, match in [
        ({"normalize": "volume"}, "normalize must be one of"),
        ({"component": "all"}, "component must be one of"),
        ({"order": 4}, "order must be one of"),
        ({"k": 0}, "k must be a positive integer"),
        ({"k": 2.5}, "k must be a positive integer"),
    ]:
        with pytest.raises(ValueError, match=match):
            mesh_spectrum(v, f, **kwargs)
