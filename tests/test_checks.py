"""Tests of spec2shape.geometry.checks against hand-built meshes with known topology."""

import numpy as np
import pytest
import trimesh

from spec2shape.geometry.checks import (
    check_manifold,
    connected_components,
    largest_component,
    validate_mesh,
)


def _square():
    """Unit square split into two triangles."""
    v = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return v, f


def test_validate_returns_canonical_dtypes():
    v, f = _square()
    v2, f2 = validate_mesh(v.astype(np.float32), f.astype(np.int32))
    assert v2.dtype == np.float64 and f2.dtype == np.int64
    np.testing.assert_array_equal(v2, v)
    np.testing.assert_array_equal(f2, f)


@pytest.mark.parametrize(
    "vertices, faces, match",
    [
        (np.zeros((4, 4)), np.array([[0, 1, 2]]), r"vertices must have shape \(n, d\)"),
        (np.zeros(4), np.array([[0, 1, 2]]), r"vertices must have shape"),
        (np.eye(3), np.array([[0, 1, 2, 0]]), r"faces must have shape \(m, 3\)"),
        (np.eye(3), np.zeros((0, 3), dtype=int), "no faces"),
        (np.eye(3), np.array([[0.0, 1.0, 2.0]]), "integer dtype"),
    ],
)
def test_validate_rejects_shapes_and_dtypes(vertices, faces, match):
    with pytest.raises(ValueError, match=match):
        validate_mesh(vertices, faces, source="my.obj")


def test_validate_names_nan_vertices_and_source():
    v, f = _square()
    v[2, 1] = np.nan
    v[3, 0] = np.inf
    with pytest.raises(ValueError, match=r"my\.obj: 2 vertices .*NaN.*\[2, 3\]"):
        validate_mesh(v, f, source="my.obj")


def test_validate_names_out_of_range_faces():
    v, f = _square()
    f = np.array([[0, 1, 2], [0, 2, 4], [-1, 0, 1]])
    with pytest.raises(ValueError, match=r"2 faces reference .*\[0, 4\).*\[1, 2\]"):
        validate_mesh(v, f)


def test_validate_names_degenerate_faces():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0], [0, 1, 0]])
    # face 1 is collinear (0, 1, 3 lie on the x axis), face 2 repeats a vertex
    f = np.array([[0, 1, 2], [0, 1, 3], [2, 2, 4], [0, 2, 4]])
    with pytest.raises(ValueError, match=r"2 degenerate .*face indices \[1, 2\]"):
        validate_mesh(v, f)


def _collinear_triangles(m=300, seed=0):
    """m triangles whose third vertex is interpolated on the first edge (collinear up to
    round-off), each beside a regular triangle on the same edge."""
    rng = np.random.default_rng(seed)
    a, d = rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
    t = rng.uniform(0.1, 0.9, size=(m, 1))
    off = a + np.cross(d, rng.normal(size=(m, 3)))
    v = np.concatenate([a, a + d, a + t * d, off])
    i = np.arange(m)
    f = np.concatenate([np.stack([i, i + m, i + 2 * m], 1), np.stack([i, i + m, i + 3 * m], 1)])
    return v, f


def test_cleaned_collinear_faces_always_validate():
    # clean_mesh and validate_mesh share one rule (degenerate_faces): every round-off
    # collinear face is dropped and the result validates. With the Gram-determinant area
    # (cancellation noise ~1e-8 of |e|^2 against a 1e-12 tolerance) 49 of these survived
    # clean_mesh and were then rejected by validate_mesh.
    from spec2shape.geometry.checks import degenerate_faces
    from spec2shape.geometry.io import clean_mesh

    v, f = _collinear_triangles()
    m = len(f) // 2
    np.testing.assert_array_equal(degenerate_faces(v, f), np.arange(2 * m) < m)
    vc, fc, report = clean_mesh(v, f)
    assert report.degenerate_faces == m and len(fc) == m
    validate_mesh(vc, fc)


def test_validate_rejects_slivers_the_fem_cannot_measure():
    # Height 1e-9 of the edge: a nonzero area, but below the FEM's Gram-determinant round-off.
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1e-9, 0], [0.5, 1, 0]])
    f = np.array([[0, 1, 2], [0, 3, 1]])
    with pytest.raises(ValueError, match=r"1 degenerate .*face indices \[0\]"):
        validate_mesh(v, f)
    validate_mesh(v * [1, 1e4, 1], f)  # height 1e-5 of the edge: kept


def test_validate_keeps_small_but_regular_faces():
    # Scale must not matter: a tiny equilateral-ish mesh is fine.
    v, f = _square()
    validate_mesh(v * 1e-9, f)


def test_connected_components_counts_and_labels():
    v, f = _square()
    f2 = np.vstack([f, f + 4])
    n, labels = connected_components(f2, 9)  # vertex 8 is unreferenced
    assert n == 3
    assert len(set(labels[:4])) == 1 and len(set(labels[4:8])) == 1
    assert labels[0] != labels[4] and labels[8] not in (labels[0], labels[4])


def test_largest_component_reindexes():
    small_v, small_f = _square()
    big = trimesh.creation.icosphere(subdivisions=1)
    v = np.vstack([small_v @ np.eye(2, 3), big.vertices])
    f = np.vstack([small_f, big.faces + 4])
    v2, f2, kept = largest_component(v, f)
    np.testing.assert_array_equal(kept, np.arange(4, 4 + len(big.vertices)))
    np.testing.assert_array_equal(v2, big.vertices)
    np.testing.assert_array_equal(f2, big.faces)


def test_check_manifold_accepts_closed_and_open_surfaces():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    check_manifold(sphere.faces)
    check_manifold(sphere.faces[:100])  # a patch with boundary
    check_manifold(_square()[1])


def test_check_manifold_rejects_edge_with_three_faces():
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    with pytest.raises(ValueError, match=r"1 non-manifold edges .*\(0, 1\) in faces \[0, 1, 2\]"):
        check_manifold(f)


def test_check_manifold_rejects_bowtie_vertex():
    # Two triangles touching only at vertex 0.
    f = np.array([[0, 1, 2], [0, 3, 4]])
    with pytest.raises(ValueError, match=r"1 non-manifold vertices .*vertex 0 in faces \[0, 1\]"):
        check_manifold(f)


def test_check_manifold_rejects_duplicate_face():
    with pytest.raises(ValueError, match=r"faces \[0, 1\] = \[0, 1, 2\] \(one reversed\)"):
        check_manifold(np.array([[0, 1, 2], [2, 1, 0]]))
