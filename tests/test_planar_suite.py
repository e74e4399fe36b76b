"""The planar isospectralization suite's targets (benchmarks/bench_planar_suite.py)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from spec2shape.spectral import planar_spectrum
from spec2shape.spectral.planar import polygon_area

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_planar_suite.py"


@pytest.fixture(scope="module")
def suite():
    spec = importlib.util.spec_from_file_location("bench_planar_suite", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_targets_and_starts_are_unit_area_and_cover_the_kinds(suite):
    assert len(suite.TARGETS) >= 12
    kinds = " ".join(kind for kind, _ in suite.TARGETS.values())
    for word in ("convex", "non-convex", "polygonal", "smooth", "elongated", "neck", "lobes"):
        assert word in kinds, word
    shapes = [xy for _, xy in suite.TARGETS.values()] + [f() for f in suite.STARTS.values()]
    for xy in shapes:
        assert polygon_area(xy) == pytest.approx(1.0, rel=1e-12)
        assert np.abs(xy.mean(0)).max() < 0.2  # roughly centred (vertex mean, not centroid)


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_the_gww_pair_is_isospectral_and_not_congruent(suite, boundary):
    # Gordon-Webb-Wolpert: the same spectrum (a known identity) from different drums.
    a, b = suite.TARGETS["gww_a"][1], suite.TARGETS["gww_b"][1]
    ev_a, ev_b = (planar_spectrum(xy, k=10, order=3, boundary=boundary, max_area=1 / 1500)
                  for xy in (a, b))  # fmt: skip
    assert np.max(np.abs(ev_a / ev_b - 1)) < 2e-4
    # Not congruent: their sorted vertex-to-vertex distances differ.
    dist = [np.sort(np.linalg.norm(xy[:, None] - xy[None], axis=-1).ravel()) for xy in (a, b)]
    assert np.abs(dist[0] - dist[1]).max() > 0.1
    # ... while a square is checked against its exact spectrum (π² (m² + n²), unit side).
    square = planar_spectrum(suite.TARGETS["square"][1], k=4, order=3, boundary="dirichlet")
    np.testing.assert_allclose(square / np.pi**2, [2, 5, 5, 8], rtol=1e-6)
