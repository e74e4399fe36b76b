"""Synthetic style-transfer ground truth: the generator's tube with one donor's style and the
other's pose, checked against the stored shapes it must reproduce."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import torch

from spec2shape.apps.style_eval import GENERATOR, evaluate_style_transfer, synthetic_tube
from spec2shape.data.store import write_dataset
from spec2shape.models import SpectralAutoencoder
from spec2shape.runs.inputs import RunData
from spec2shape.sources.synthetic.tubes import SyntheticConfig, generate_synthetic

MLP = "spec2shape.models.components.mlp."
K = 4


@pytest.fixture(scope="module")
def tubes(tmp_path_factory):
    cfg = SyntheticConfig(n_styles=4, poses_per_style=3, n_rings=6, n_around=6, seed=3)
    data = generate_synthetic(cfg)
    n = len(data["vertices"])
    evals = np.sort(np.random.default_rng(0).uniform(1, 10, (n, K)), axis=1)  # stand-ins
    split = np.array(["train"] * 6 + ["test"] * (n - 6))
    path = write_dataset(
        tmp_path_factory.mktemp("tubes") / "tubes.h5",
        vertices=data["vertices"],
        faces=data["faces"],
        K=K,
        split=split,
        labels=data["labels"],
        factors=data["factors"],
        evals=evals,
        attrs={"generator": GENERATOR, "parameters": {**asdict(cfg), "K": K}},
    )
    return RunData.open(path, K)


def test_ground_truth_reproduces_the_stored_shapes(tubes):
    style = tubes.labels["style"]
    for s in range(len(style)):
        np.testing.assert_allclose(synthetic_tube(tubes, s, s), tubes.vertices[s], atol=1e-5)
    # Same style, other pose: the truth is the pose donor itself.
    s, p = 0, 2
    assert style[s] == style[p]
    np.testing.assert_allclose(synthetic_tube(tubes, s, p), tubes.vertices[p], atol=1e-5)
    # Another style in p's pose differs from both donors.
    q = int(np.flatnonzero(style != style[p])[0])
    truth = synthetic_tube(tubes, q, p)
    assert np.abs(truth - tubes.vertices[p]).max() > 1e-2
    assert np.abs(truth - tubes.vertices[q]).max() > 1e-2


def test_evaluation_reports_errors_against_the_generator(tubes):
    n = tubes.vertices.shape[1]
    mesh = {"n_vertices": n, "dim": 3, "latent_dim": 3}
    torch.manual_seed(0)
    model = SpectralAutoencoder(
        encoder={"_target_": MLP + "MeshEncoder", **mesh, "hidden": [16]},
        decoder={"_target_": MLP + "MeshDecoder", **mesh, "hidden": [16]},
        pi={"_target_": MLP + "SpectralMLP", "in_features": K, "out_features": 3, "hidden": [8]},
        rho={"_target_": MLP + "SpectralMLP", "in_features": 3, "out_features": K, "hidden": [8]},
        k=K,
        latent_dim=3,
        n_vertices=n,
        shape_normalization="vertex",
    ).eval()
    out = evaluate_style_transfer(model, tubes, n_pairs=3, seed=1, steps=3)
    pairs = out["pairs"]
    style = tubes.labels["style"]
    assert all(style[s] != style[p] for s, p in pairs)
    expected = [
        ((tubes.vertices[p] - synthetic_tube(tubes, s, p)) ** 2).sum(1).mean() for s, p in pairs
    ]
    np.testing.assert_allclose(out["per_pair"]["shape_error/pose_input"], expected, rtol=1e-6)
    assert out["summary"]["shape_error/result"]["mean"] > 0


def test_non_synthetic_data_is_refused(tubes):
    other = RunData(
        tubes.path,
        tubes.vertices,
        tubes.faces,
        tubes.evals,
        tubes.splits,
        tubes.labels,
        {},
        attrs={},
    )
    with pytest.raises(ValueError, match="needs data=synthetic"):
        synthetic_tube(other, 0, 1)
