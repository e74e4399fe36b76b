"""Meshes whose FEM spectrum would be silently wrong are refused, in mesh_spectrum and in data
preparation, with messages naming the faces/vertices and a fix that works (issue 14).

Reference values: the spectrum of the clean icosphere, and that mesh's own area; a
duplicated face adds its area again (so M is wrong by a known amount).
"""

import h5py
import numpy as np
import pytest
import trimesh

from spec2shape.data import compute_spectra, write_dataset
from spec2shape.geometry.checks import check_manifold, manifold_fans
from spec2shape.geometry.io import clean_mesh
from spec2shape.spectral import mesh_spectrum
from spec2shape.spectral.fem import fem_matrices


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=2)  # 162 vertices, 320 faces
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.fixture(scope="module")
def sphere_evals(sphere):
    return mesh_spectrum(*sphere, k=6)


def _bowtie(v, f):
    """Two copies of the sphere touching at vertex 0 (the second reflected through it)."""
    n = len(v)
    v2 = np.vstack([v, 2 * v[0] - v[1:]])
    other = np.where(f == 0, 0, f + n - 1)
    return v2, np.vstack([f, other])


def _fin(v, f):
    """The sphere plus one extra face on the edge of face 0's first two vertices."""
    a, b = f[0, 0], f[0, 1]
    tip = (v[a] + v[b]) * 1.5
    return np.vstack([v, tip]), np.vstack([f, [[a, b, len(v)]]])


def test_duplicated_faces_are_refused_and_named(sphere, sphere_evals):
    v, f = sphere
    # The assembly counts a copy's area again (trimesh's face areas as the reference), so a
    # spectrum of this mesh would be wrong without any numerical sign: it must be refused.
    copies = [3, 7, 11, 13, 17]
    dup = np.vstack([f, f[copies]])
    _, M = fem_matrices(v, dup, order=1)
    _, M0 = fem_matrices(v, f, order=1)
    areas = trimesh.Trimesh(v, f, process=False).area_faces
    assert M.sum() - M0.sum() == pytest.approx(areas[copies].sum(), rel=1e-12)
    with pytest.raises(ValueError, match=r"5 faces duplicate another .*faces \[3, 320\]") as err:
        mesh_spectrum(v, dup, k=6)
    assert "clean_mesh" in str(err.value)
    v2, f2, report = clean_mesh(v, dup)
    assert report.duplicate_faces == 5
    np.testing.assert_allclose(mesh_spectrum(v2, f2, k=6), sphere_evals, rtol=1e-12)


def test_duplicated_reversed_face_is_refused(sphere):
    v, f = sphere
    with pytest.raises(ValueError, match=r"faces \[0, 320\] = .*\(one reversed\)"):
        mesh_spectrum(v, np.vstack([f, f[:1, ::-1]]), k=6)


def test_non_manifold_edge_is_refused_and_split_repairs_it(sphere, sphere_evals):
    v, f = _fin(*sphere)
    a, b = sorted(f[0, :2])
    with pytest.raises(ValueError, match=rf"non-manifold edges .*\({a}, {b}\) in faces \["):
        mesh_spectrum(v, f, k=6)
    v2, f2, report = clean_mesh(v, f, split_nonmanifold=True)
    assert report.split_vertices == 2  # the fin gets its own copies of a and b
    check_manifold(f2)
    # The fin is now a separate component; the sphere is intact.
    np.testing.assert_allclose(
        mesh_spectrum(v2, f2, k=6, component="largest"), sphere_evals, rtol=1e-12
    )


def test_bowtie_vertex_is_refused_and_split_repairs_it(sphere, sphere_evals):
    v, f = _bowtie(*sphere)
    with pytest.raises(ValueError, match=r"1 non-manifold vertices .*vertex 0 in faces \[0, "):
        mesh_spectrum(v, f, k=6)
    v2, f2, report = clean_mesh(v, f, split_nonmanifold=True)
    assert report.split_vertices == 1
    np.testing.assert_array_equal(v2[report.source_vertex == 0], v[[0, 0]])
    np.testing.assert_allclose(
        mesh_spectrum(v2, f2, k=6, component="largest"), sphere_evals, rtol=1e-10
    )


def test_manifold_fans_leaves_a_manifold_mesh_unchanged(sphere):
    _, f = sphere
    f2, source = manifold_fans(f)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(source, np.arange(f.max() + 1))


def test_fem_matrices_refuses_unused_vertices_so_mass_is_definite(sphere):
    v, f = sphere
    with pytest.raises(ValueError, match=r"1 vertices are used by no face.*\[162\]"):
        fem_matrices(np.vstack([v, [[3.0, 3, 3]]]), f)
    _, M = fem_matrices(v, f, order=3)
    assert M.diagonal().min() > 0  # as documented: positive definite


@pytest.mark.parametrize(
    "scale, match", [(1e100, "overflow"), (1e-100, "underflow"), (1e300, "overflow")]
)
def test_overflow_and_underflow_have_their_own_message(sphere, scale, match):
    v, f = sphere
    for call in (mesh_spectrum, fem_matrices):
        with pytest.raises(ValueError, match=rf"span .*{match}.*Rescale"):
            call(v * scale, f)
    # Still fine far inside the range (eigenvalues scale as 1/s²).
    ref = mesh_spectrum(v, f, k=3)
    np.testing.assert_allclose(mesh_spectrum(v * 1e20, f, k=3) * 1e40, ref, rtol=1e-8)


def test_compute_spectra_refuses_non_manifold_shared_faces(tmp_path, sphere):
    v, f = _bowtie(*sphere)
    path = write_dataset(tmp_path / "bowtie.h5", vertices=np.stack([v, 1.1 * v]), faces=f, K=4)
    with pytest.raises(ValueError, match=r"bowtie\.h5: field 'faces'.*vertex 0 in faces"):
        compute_spectra(path, progress=False)
    with h5py.File(path) as h5:
        assert not h5["evals_done"][()].any()


def test_compute_spectra_records_a_ragged_duplicate_face_by_name(tmp_path, sphere):
    v, f = sphere
    path = write_dataset(
        tmp_path / "ragged.h5",
        vertices=[v, v],
        faces=[f, np.vstack([f, f[:1]])],
        K=4,
    )
    report = compute_spectra(path, progress=False, allow_failures=True)
    assert list(report.failures["/"]) == [1]
    assert "faces [0, 320]" in report.failures["/"][1]


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda t, rng: np.c_[t, 2 * t, 3 * t], r"200 points lie on a line \(rows \[0, 1"),
        (lambda t, rng: np.c_[t, 2 * t], r"lie on a line"),
        (lambda t, rng: np.c_[t, 2 * t, 3 * t + 1e-14 * rng.normal(size=t.size)], "on a line"),
        (lambda t, rng: rng.normal(size=(8, 3)), r"n_neighbors in \[3, n - 1 = 7\]"),
    ],
)
def test_local_triangulation_validates_before_calling_the_library(make, match):
    from spec2shape.spectral.pointcloud import point_cloud_spectrum

    pytest.importorskip("robust_laplacian")
    rng = np.random.default_rng(0)
    points = make(rng.uniform(0, 1, 200), rng)
    with pytest.raises(ValueError, match=match):
        point_cloud_spectrum(points, k=5, method="local_triangulation")
