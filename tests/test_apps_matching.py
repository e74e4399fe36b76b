"""Matching geometry: ICP, remeshing with ground truth, geodesic errors, the curve."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from spec2shape.apps.matching import icp_match
from spec2shape.apps.matching_eval import (
    MatchingPair,
    cumulative_curve,
    evaluate_matching,
    geodesic_errors,
    ground_truth_map,
    remesh,
)


def _bumpy_sphere():
    """An asymmetric closed surface (so a rigid motion is identifiable)."""
    s = trimesh.creation.icosphere(subdivisions=3)
    v = s.vertices * np.array([1.5, 0.8, 0.4])
    v = v * (1 + 0.3 * np.exp(-4 * ((v[:, [0]] - 1) ** 2 + (v[:, [1]] - 0.3) ** 2)))
    return v, np.asarray(s.faces)


def test_icp_recovers_a_known_rigid_motion():
    v, _ = _bumpy_sphere()
    rot = Rotation.from_euler("xyz", [8, -6, 10], degrees=True).as_matrix()
    moved = v @ rot.T + np.array([0.05, -0.03, 0.02])
    p2p, matrix = icp_match(v, moved, iterations=100)
    np.testing.assert_allclose(matrix[:3, :3], rot, atol=1e-3)
    np.testing.assert_allclose(matrix[:3, 3], [0.05, -0.03, 0.02], atol=1e-3)
    assert np.mean(p2p == np.arange(len(v))) > 0.99


def test_remeshed_copy_has_new_connectivity_and_exact_ground_truth():
    v, f = _bumpy_sphere()
    va, fa = remesh(v, f, 500, seed=1)
    vb, fb = remesh(v, f, 450, seed=2)
    assert len(va) != len(vb) and abs(len(va) - 500) <= 25
    # Same surface on both sides: the true image of a vertex of A is the B vertex nearest it
    # (up to near-ties: decimated vertices sit slightly off the surface they are projected on).
    truth = ground_truth_map(f, v, v, va, vb)
    nearest = trimesh.proximity.ProximityQuery(trimesh.Trimesh(vb, fb, process=False))
    _, direct = nearest.vertex(va)
    assert np.mean(truth == direct) > 0.99


def test_geodesic_errors_are_zero_for_the_truth_and_scale_with_distance():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    v, f = sphere.vertices, sphere.faces
    truth = np.arange(len(v))
    assert np.all(geodesic_errors(v, f, truth, truth) == 0)
    # The antipode of every vertex: geodesic distance π on the unit sphere, area 4π.
    antipode = trimesh.proximity.ProximityQuery(sphere).vertex(-v)[1]
    err = geodesic_errors(v, f, antipode, truth)
    np.testing.assert_allclose(err, np.pi / np.sqrt(4 * np.pi), rtol=0.03)
    curve = cumulative_curve(np.array([0.0, 0.1, 0.2, 0.3]), [0.0, 0.15, 0.25])
    np.testing.assert_allclose(curve, [0.25, 0.5, 0.75])


def test_icp_refuses_empty_input():
    with pytest.raises(ValueError, match="shape A must be"):
        icp_match(np.zeros((0, 3)), np.ones((5, 3)))


def test_evaluation_with_every_pair_skipped_says_so():
    # A mesh the FEM refuses (face 1 is collinear): the pair is skipped with a warning, and
    # with nothing left the run must end with a clear message, not an empty concatenate.
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    f = np.array([[0, 1, 2], [0, 1, 3]])
    pair = MatchingPair(v, f, v, f, v, v, 0, 1)
    model = SimpleNamespace(hparams=SimpleNamespace(k=3))
    with pytest.raises(ValueError, match=r"all 1 pairs were skipped"):
        evaluate_matching(model, [pair], f)
