"""The paper's numbers (Marin et al., 3DV 2020), printed beside ours in every report.

Transcribed from the paper's tables and Fig. 11 legend (the project's
``shared/paper/REFERENCE.md``); COMA faces in metres, 3,931-vertex template, 100 test shapes
× 4 resolutions. Shape errors are raw m² (the paper prints them ×1e-5); spectrum errors are
the unit-free mean total error Σ_i |λ̂_i − λ_i| / λ_i, i = 1..30. Keys of the resolution
dictionaries: ``None`` = full resolution, else the vertex count of the re-meshed input.
"""

from __future__ import annotations

__all__ = ["PAPER_SOURCE", "TABLE1", "TABLE2", "FIG11"]

PAPER_SOURCE = "Marin et al. 3DV 2020 (COMA, 3,931-vertex template)"

# Table 1 — shape from spectrum, k = 30, m² (None = out of memory / not reported).
TABLE1 = {
    "Ours": {None: 1.61e-5, 1000: 1.62e-5, 500: 1.71e-5, 200: 2.13e-5},
    "Ours without ρ": {None: 1.89e-5, 1000: 1.82e-5, 500: 2.06e-5, 200: 2.42e-5},
    "NN": {None: 4.45e-5, 1000: 4.63e-5, 500: 4.01e-5, 200: 2.65e-5},
    "Cosmo et al. (isospectralization)": {1000: 16.4e-5, 500: 7.11e-5, 200: 4.08e-5},
}

# Table 2 — number of eigenvalues k, m².
TABLE2 = {
    15: {None: 3.74e-5, 1000: 3.78e-5, 500: 3.72e-5, 200: 3.59e-5},
    30: {None: 1.61e-5, 1000: 1.62e-5, 500: 1.71e-5, 200: 2.13e-5},
    60: {None: 1.60e-5, 1000: 1.52e-5, 500: 1.79e-5, 200: 2.05e-5},
}

# Fig. 11 — spectrum estimation from point clouds, mean total error (k = 30). Keys: our
# method names (SpectrumEstimationCurves) → {our test-set name → value}; "vertex_subset" is
# the paper's training-like sampling of faces, "resampled" its non-uniform one.
FIG11 = {
    "local_triangulation": {"vertex_subset": 1.12, "resampled": 1.92, "shapenet": 12.0},
    "belkin": {"vertex_subset": 8.82, "resampled": 2.30, "shapenet": 6.81},
    "nn_latent": {"vertex_subset": 2.14, "resampled": 1.75, "shapenet": 3.07},
    "ours": {"vertex_subset": 0.66, "resampled": 0.67, "shapenet": 2.14},
}
