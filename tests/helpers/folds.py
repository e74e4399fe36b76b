"""A tiny leave-one-subject-out fold file (the layout of data_prep/ict_facekit.py --folds)."""

from __future__ import annotations

import numpy as np
import trimesh

from helpers.spectra import sphere_eigenvalues
from spec2shape.data.store import write_dataset
from spec2shape.sources.ict_facekit import ICTFaceConfig, sample_sequence_factors
from spec2shape.sources.ict_facekit.dataset import _write_folds

NAMES = [f"e{i}" for i in range(20)]


def fold_file(path, with_folds=True):
    """A tiny fold file: 7 identities (5 + 1 + 1), 2 expressions × 5 frames, 4-frame
    sub-samples, 6 folds; each shape a sphere of its own radius with the analytic spectrum,
    one coarser variant of every ever-tested shape."""
    cfg = ICTFaceConfig(
        protocol="sequences", identities_per_split=(5, 1, 1), n_identity_modes=2,
        n_expression_types=2, expressions_per_identity=1, frames_per_sequence=5,
        eval_shapes=4, folds=6 if with_folds else 0,
    )  # fmt: skip
    fac = sample_sequence_factors(cfg, 2, NAMES)
    sphere = trimesh.creation.icosphere(subdivisions=1)
    coarse = trimesh.creation.icosphere(subdivisions=0)
    n = fac["identity"].size
    radius = 1.0 + 0.01 * np.arange(n)
    vertices = radius[:, None, None] * np.asarray(sphere.vertices)[None]
    rows = fac["eval_rows"] if with_folds else np.flatnonzero(fac["split"] == "test")
    write_dataset(
        path, vertices=vertices.astype(np.float32), faces=np.asarray(sphere.faces), K=6,
        split=fac["split"], evals=sphere_eigenvalues(6, radius),
        labels={"identity": fac["identity"]},
        variants={"res12": {
            "vertices": [(radius[r] * coarse.vertices).astype(np.float32) for r in rows],
            "faces": [np.asarray(coarse.faces)] * len(rows), "source_index": rows,
            "evals": sphere_eigenvalues(6, radius[rows]),
        }},
        attrs={"source": "test", "generator": "icosphere", "length_unit": "m"},
    )  # fmt: skip
    if with_folds:
        _write_folds(path, fac["fold_split"], fac["fold_test"], fac["fold_val"])
    return path, fac
