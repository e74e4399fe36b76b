"""Quadric decimation and barycentric transfer (spec2shape.geometry.remesh)."""

import logging

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from spec2shape.geometry import remesh
from spec2shape.geometry.checks import check_manifold, connected_components
from spec2shape.geometry.remesh import (
    apply_barycentric,
    barycentric_coordinates,
    barycentric_transfer,
    decimate,
)


@pytest.fixture(scope="module")
def sphere5():
    ico = trimesh.creation.icosphere(subdivisions=5)  # 10,242 vertices on the unit sphere
    return np.asarray(ico.vertices), np.asarray(ico.faces)


def _area(v, f):
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    return q * np.sign(np.diag(r))


@pytest.mark.parametrize("target", [1000, 500, 200])
def test_decimate_sphere_to_paper_resolutions(sphere5, target, caplog):
    v, f = sphere5
    with caplog.at_level(logging.WARNING, logger="spec2shape.geometry.remesh"):
        v_lo, f_lo = decimate(v, f, target)
    assert caplog.text == ""  # no topology or target warnings
    assert abs(v_lo.shape[0] - target) <= 0.05 * target
    assert v_lo.dtype == np.float64 and f_lo.dtype == np.int64
    # Still one closed manifold sphere: one component, every edge in exactly two faces,
    # Euler characteristic V - E + F = 2.
    n_comp, _ = connected_components(f_lo, v_lo.shape[0])
    assert n_comp == 1
    check_manifold(f_lo)
    edges = np.sort(np.concatenate([f_lo[:, [0, 1]], f_lo[:, [1, 2]], f_lo[:, [2, 0]]]), axis=1)
    _, edge_count = np.unique(edges, axis=0, return_counts=True)
    assert (edge_count == 2).all()
    assert v_lo.shape[0] - edge_count.size + f_lo.shape[0] == 2
    # Geometry: area within 1% of the full mesh; vertices off the unit sphere by less than
    # a chord's sagitta h^2 / 8 at twice the mean edge length h (quadric placement moves
    # collapsed vertices off the surface by about that much).
    assert _area(v_lo, f_lo).sum() == pytest.approx(_area(v, f).sum(), rel=1e-2)
    h = np.linalg.norm(v_lo[edges[:, 0]] - v_lo[edges[:, 1]], axis=1).mean()
    assert np.abs(np.linalg.norm(v_lo, axis=1) - 1.0).max() < (2 * h) ** 2 / 8


def test_decimate_rejects_bad_targets(sphere5):
    v, f = sphere5
    with pytest.raises(ValueError, match=r"target_vertices must be in \[4, 10242\)"):
        decimate(v, f, 20000)
    with pytest.raises(ValueError, match="target_vertices"):
        decimate(v, f, 3)


def test_barycentric_hand_case_square():
    # Unit square in z = 0 split along the diagonal (0,0)-(1,1).
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    q = np.array(
        [
            [0.75, 0.25, 0.7],  # above triangle 0: projects to (0.75, 0.25, 0)
            [0.25, 0.5, -0.3],  # below triangle 1: projects to (0.25, 0.5, 0)
            [1.5, 0.5, 0.3],  # outside the right edge: closest is (1, 0.5, 0)
            [-1.0, 2.0, 0.0],  # outside the corner (0, 1)
        ]
    )
    face_idx, bary = barycentric_coordinates(v, f, q)
    closest = np.array([[0.75, 0.25, 0], [0.25, 0.5, 0], [1, 0.5, 0], [0, 1, 0]])
    np.testing.assert_allclose(apply_barycentric(v, f, face_idx, bary), closest, atol=1e-12)
    assert face_idx[0] == 0 and face_idx[1] == 1
    # Triangle 0 = (0,0),(1,0),(1,1): the point (0.75, 0.25) = 0.25 p0 + 0.5 p1 + 0.25 p2.
    np.testing.assert_allclose(bary[0], [0.25, 0.5, 0.25], atol=1e-12)
    assert (bary >= 0).all()
    np.testing.assert_allclose(bary.sum(1), 1.0)


def test_barycentric_on_decimated_sphere(sphere5):
    v, f = sphere5
    v_lo, _ = decimate(v, f, 500)
    face_idx, bary = barycentric_coordinates(v, f, v_lo)
    p = apply_barycentric(v, f, face_idx, bary)
    # The closest point lies on the template and is at least as close as any vertex.
    d_closest = np.linalg.norm(v_lo - p, axis=1)
    d_vertex = cKDTree(v).query(v_lo)[0]
    assert (d_closest <= d_vertex + 1e-12).all()
    # Where the closest point is interior to its face, q - p is along the face normal.
    tri = v[f[face_idx]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    interior = (bary > 1e-6).all(axis=1)
    assert interior.sum() > 0.5 * len(v_lo)
    resid = np.linalg.norm(np.cross(v_lo - p, normal), axis=1)
    assert resid[interior].max() < 1e-9
    # Template vertices as queries come back exactly.
    fi, b = barycentric_coordinates(v, f, v[:50])
    np.testing.assert_allclose(apply_barycentric(v, f, fi, b), v[:50], atol=1e-12)


def test_apply_barycentric_batched_and_affine(sphere5):
    v, f = sphere5
    rng = np.random.default_rng(3)
    q = rng.standard_normal((64, 3)) * 1.2
    face_idx, bary = barycentric_coordinates(v, f, q)
    base = apply_barycentric(v, f, face_idx, bary)
    # Barycentric combinations commute with affine maps x -> R x + t (weights sum to 1).
    shapes = np.empty((2, 3) + v.shape)
    expected = np.empty((2, 3, 64, 3))
    for i in range(2):
        for j in range(3):
            rot, t = _rotation(3 * i + j) * (1 + j), rng.standard_normal(3)
            shapes[i, j] = v @ rot.T + t
            expected[i, j] = base @ rot.T + t
    out = apply_barycentric(shapes, f, face_idx, bary)
    assert out.shape == (2, 3, 64, 3)
    np.testing.assert_allclose(out, expected, atol=1e-12)
    np.testing.assert_allclose(barycentric_transfer(v, f, q, shapes), out, atol=1e-15)
    with pytest.raises(ValueError, match="correspondence"):
        apply_barycentric(v[:100], f, face_idx, bary)


def test_decimate_says_when_target_is_unreachable(caplog):
    # Open 30 x 30 grid: 116 boundary vertices. With the border preserved, no collapse may
    # touch them, so 50 vertices cannot be reached; decimate returns its closest try and
    # says so.
    x, y = np.meshgrid(np.arange(30.0), np.arange(30.0))
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(900)])
    i = (np.arange(29)[:, None] * 30 + np.arange(29)[None, :]).ravel()
    f = np.concatenate([np.column_stack([i, i + 1, i + 31]), np.column_stack([i, i + 31, i + 30])])
    with caplog.at_level(logging.WARNING, logger="spec2shape.geometry.remesh"):
        v_lo, f_lo = decimate(v, f, 50, preserve_border=True, source="grid")
    assert v_lo.shape[0] >= 116
    assert "grid: decimation reached" in caplog.text and "target of 50" in caplog.text
    # Without the constraint the target is reached.
    v_free, _ = decimate(v, f, 50)
    assert abs(v_free.shape[0] - 50) <= 0.05 * 50


def _folding_simplify(monkeypatch, fold):
    """Patch fast_simplification so that the aggressiveness values with ``fold(agg)`` come back
    folded: a reversed copy of their first face appended (the defect seen on a decimated ICT
    face, where it survived every face count near the target)."""
    real = remesh.fast_simplification.simplify
    calls = []

    def simplify(v, f, target_count, agg, **kwargs):
        calls.append((target_count, agg))
        v_out, f_out = real(v, f, target_count=target_count, agg=agg, **kwargs)
        if fold(agg):
            f_out = np.vstack([f_out, f_out[:1, ::-1]])
        return v_out, f_out

    monkeypatch.setattr(remesh.fast_simplification, "simplify", simplify)
    return calls


def test_decimate_replaces_a_folded_result_by_a_neighbouring_aggressiveness(
    sphere5, monkeypatch, caplog
):
    v, f = sphere5
    calls = _folding_simplify(monkeypatch, lambda agg: agg == 7.0)
    with caplog.at_level(logging.INFO, logger="spec2shape.geometry.remesh"):
        v_lo, f_lo = decimate(v, f, 500)
    check_manifold(f_lo)  # no duplicate face left
    assert connected_components(f_lo, v_lo.shape[0])[0] == 1
    assert abs(v_lo.shape[0] - 500) <= 0.05 * 500
    # the folded default (7) was replaced by its nearest neighbour, 6.5, at the same face count
    assert calls[-1] == (calls[-2][0], 6.5)
    assert "aggressiveness 7 was not manifold" in caplog.text and "used 6.5" in caplog.text
    assert "WARNING" not in caplog.text


def test_decimate_warns_when_every_neighbouring_aggressiveness_folds(sphere5, monkeypatch, caplog):
    v, f = sphere5
    _folding_simplify(monkeypatch, lambda agg: True)
    with caplog.at_level(logging.WARNING, logger="spec2shape.geometry.remesh"):
        _, f_lo = decimate(v, f, 500)
    assert "duplicate" in caplog.text
    with pytest.raises(ValueError, match="duplicate"):
        check_manifold(f_lo)  # returned as it is: the caller decides
