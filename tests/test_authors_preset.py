"""The authors' preset (model=mesh_mlp_authors) trains the same network on one dataset stored
in cm and in m; ρ's raw output is in the objective's unit (m⁻²); the batch sum; Keras' Adam
against its published update rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh
from hydra.utils import instantiate
from omegaconf import open_dict

from helpers.datasets import compose_train
from helpers.spectra import sphere_eigenvalues
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import write_dataset
from spec2shape.models.optim import KerasAdam

K = 4


def _sphere_file(path, unit: str):
    """Spheres of radius 0.07–0.13 m (face-sized), stored in ``unit``; vertices quantised to
    2^-12 m so that the cm copy (×100) is exact in float32."""
    sphere = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(0)
    radius = rng.uniform(0.07, 0.13, 24)
    jitter = rng.normal(scale=0.004, size=(24, *sphere.vertices.shape))
    metres = radius[:, None, None] * np.asarray(sphere.vertices)[None] + jitter
    metres = np.round(metres * 2**12) / 2**12
    per = {"m": 1.0, "cm": 100.0}[unit]
    return write_dataset(
        path, vertices=(metres * per).astype(np.float32), faces=np.asarray(sphere.faces),
        K=K, split=["train"] * 16 + ["val"] * 4 + ["test"] * 4,
        evals=sphere_eigenvalues(K, radius) / per**2,
        attrs={"source": "test", "generator": "icosphere", "length_unit": unit},
    )  # fmt: skip


def _authors_model(**over):
    cfg = compose_train("model=mesh_mlp_authors", f"model.k={K}")
    with open_dict(cfg):
        cfg.model.n_vertices, cfg.model.dim = 42, 3
        cfg.model.update(over)
    return instantiate(cfg.model)


def _trajectory(path, steps=60, **over):
    torch.manual_seed(0)
    model = _authors_model(**over).double()
    dm = SpectralDataModule(path, k=K, batch_size=8, seed=0)
    dm.setup()
    model.set_shape_stats(dm.train_shapes())  # "unit": no statistics
    model.set_length_unit(dm.length_unit)
    opt = model.configure_optimizers()
    assert isinstance(opt, KerasAdam) and opt.defaults["eps_hat"] == 1e-7
    # The loader's order and rows; the eigenvalues in float64 (the loader's float32 copies of
    # λ_cm and λ_m round differently, and 60 steps amplify that noise).
    rows = dm.split_indices("train")
    evals64 = dict(zip(rows.tolist(), dm.train_evals(), strict=True))
    model.train()
    losses = []
    loader = dm.train_dataloader()  # one sampler: a new shuffle on every pass
    while len(losses) < steps:
        for batch in loader:
            batch = {
                "vertices": batch["vertices"].double(),
                "evals": torch.as_tensor(np.stack([evals64[int(r)] for r in batch["index"]])),
                "index": batch["index"],
            }
            terms = model._losses(batch)
            opt.zero_grad()
            terms["loss"].backward()
            opt.step()
            losses.append([float(terms[t].detach()) for t in ("loss", "recon", "pi", "rho")])
    return np.asarray(losses[:steps])


def test_authors_preset_trains_the_same_on_cm_and_m_files(tmp_path):
    metres = _trajectory(_sphere_file(tmp_path / "m.h5", "m"))
    cm = _trajectory(_sphere_file(tmp_path / "cm.h5", "cm"))
    assert len(metres) >= 50
    np.testing.assert_allclose(cm, metres, rtol=1e-5, atol=0)
    # It trains (the loss falls; slowly: ρ's raw output must climb to λ ≈ 200–1,200 m⁻² at
    # lr 1e-4), and every term is alive.
    assert metres[-10:, 0].mean() < 0.99 * metres[:10, 0].mean()
    assert (metres[:, 1:] > 0).all()
    # Control: the old parametrisation (raw ρ in the data's unit, a fixed ×1e4 output gain
    # for cm data) trains another network on the cm file.
    legacy = _trajectory(tmp_path / "cm.h5", rho_output_unit="data")
    assert np.abs(legacy[:, 3] / cm[:, 3] - 1).max() > 1e-2


def test_authors_preset_sums_the_loss_over_the_batch(tmp_path):
    torch.manual_seed(0)
    summed = _authors_model().double()
    mean = _authors_model(batch_reduction="mean").double()
    mean.load_state_dict(summed.state_dict())
    x = torch.randn(5, 42, 3, dtype=torch.float64) * 0.1
    batch = {"vertices": x, "evals": torch.rand(5, K, dtype=torch.float64) * 1e3 + 100}
    with torch.no_grad():
        a, b = summed._losses(batch), mean._losses(batch)
    for t in ("recon", "pi", "rho"):  # the logged per-shape means are the same
        assert float(a[t]) == pytest.approx(float(b[t]), rel=1e-12)
    assert float(a["loss"]) == pytest.approx(5 * float(b["loss"]), rel=1e-12)
    # Per-shape sum by hand: Σ_b [Σ_v ⅓‖·‖² + α(ℓ_π + ℓ_ρ)].
    by_hand = 0.0
    for i in range(5):
        one = {key: v[i : i + 1] for key, v in batch.items()}
        summed.eval()  # batch norm in eval mode: rows independent
        t = summed._losses(one)
        by_hand += float(t["recon"]) + summed.hparams.alpha * float(t["lambda"])
    summed.eval()
    assert float(summed._losses(batch)["loss"]) == pytest.approx(by_hand, rel=1e-10)


def _keras_adam_reference(grads, lr, eps_hat, b1=0.9, b2=0.999, theta0=0.0):
    """tf.keras.optimizers.Adam's documented update, written out in numpy."""
    theta, m, v = theta0, 0.0, 0.0
    out = []
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        theta = theta - lr * math.sqrt(1 - b2**t) / (1 - b1**t) * m / (math.sqrt(v) + eps_hat)
        out.append(theta)
    return np.asarray(out)


@pytest.mark.parametrize("fused", [False, True])
def test_keras_adam_matches_the_keras_update_rule(fused):
    # Gradients of the size of ε̂ / √(1 − β₂ᵗ), where torch's and Keras' ε differ most.
    grads = [3e-7, -1e-7, 5e-7, 2e-7, -4e-7, 1e-6, 2e-7]
    p = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    opt = KerasAdam([p], lr=1e-4, fused=fused)
    got = []
    for g in grads:
        p.grad = torch.tensor([g], dtype=torch.float64)
        opt.step()
        got.append(float(p.detach()))
    want = _keras_adam_reference(grads, 1e-4, 1e-7)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)
    # torch's Adam with the same ε is another optimiser at these gradient sizes.
    q = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    torch_adam = torch.optim.Adam([q], lr=1e-4, eps=1e-7)
    for g in grads:
        q.grad = torch.tensor([g], dtype=torch.float64)
        torch_adam.step()
    assert abs(float(q.detach()) - want[-1]) > 0.1 * abs(want[-1])
    # The state survives a checkpoint round trip (ε̂ kept, step count continues).
    opt2 = KerasAdam([p], lr=1e-4)
    opt2.load_state_dict(opt.state_dict())
    assert opt2.param_groups[0]["eps_hat"] == 1e-7
    with pytest.raises(ValueError, match="amsgrad"):
        KerasAdam([p], amsgrad=True)
