"""The training objective: both reductions by hand, unsquared Chamfer, units, gradient norms.

Hand-computed cases replace the four networks by constants, so every term is a number
worked out on paper; the unit test trains the same shapes stored in metres and in
centimetres with α ≠ 0 and compares the parameter updates.
"""

from __future__ import annotations

import logging

import h5py
import numpy as np
import pytest
import torch
from torch import nn

from helpers.models import model_kwargs, scaled_family
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.store import open_dataset, write_dataset
from spec2shape.models import SpectralAutoencoder


class _Constant(nn.Module):
    """Ignores its input and returns a fixed row for every batch element."""

    def __init__(self, value):
        super().__init__()
        self.register_buffer("value", torch.as_tensor(value, dtype=torch.float64))
        self.anchor = nn.Parameter(torch.zeros(()))  # so that the output needs grad

    def forward(self, inp):
        return (self.value + 0 * self.anchor).expand(inp.shape[0], *self.value.shape)


def _constant_model(**over):
    # n = 2 vertices, d = 3, latent m = 2, k = 4: the π and ρ means differ (1/m vs 1/k).
    model = SpectralAutoencoder(
        **model_kwargs(n=2, k=4, latent=2, shape_normalization="none", **over)
    ).double()
    x = torch.zeros(1, 2, 3, dtype=torch.float64)
    lam = torch.tensor([[1.0, 2.0, 3.0, 4.0]], dtype=torch.float64)
    model.encoder = _Constant([0.0, 0.0])  # z = E(X) = (0, 0)
    model.decoder = _Constant([[1.0, 2.0, 2.0], [0.0, 0.0, 3.0]])  # ‖x̂_v − x_v‖² = 9, 9
    model.pi = _Constant([1.0, -1.0])  # ‖π(λ) − z‖² = 2
    model.rho = _Constant([3.0, 2.0, 3.0, 4.0])  # ‖ρ(z) − λ‖² = 4 (first eigenvalue off by 2)
    return model, {"vertices": x, "evals": lam, "index": torch.zeros(1, dtype=torch.int64)}


def test_authors_reduction_by_hand():
    model, batch = _constant_model(alpha=0.5, loss_reduction="authors")
    terms = model._losses(batch)
    # ℓ_X = Σ_v (1/3)‖·‖² = 3 + 3; ℓ_π = 2 / m = 1; ℓ_ρ = 4 / k = 1
    assert float(terms["recon"]) == pytest.approx(6.0)
    assert float(terms["pi"]) == pytest.approx(1.0)
    assert float(terms["rho"]) == pytest.approx(1.0)
    assert float(terms["loss"]) == pytest.approx(6.0 + 0.5 * 2.0)


def test_mean_reduction_by_hand():
    model, batch = _constant_model(alpha=0.5, loss_reduction="mean")
    terms = model._losses(batch)
    # Eqs. 3-5: ℓ_X = (1/n) Σ_v ‖·‖² = 9; ℓ_λ = (2 + 4) / k = 1.5
    assert float(terms["recon"]) == pytest.approx(9.0)
    assert float(terms["pi"]) == pytest.approx(0.5)
    assert float(terms["rho"]) == pytest.approx(1.0)
    assert float(terms["loss"]) == pytest.approx(9.0 + 0.5 * 1.5)


def test_objective_is_in_metres_for_centimetre_data():
    model, batch = _constant_model(alpha=0.5, loss_reduction="authors")
    model.set_length_unit("cm")  # c = 0.01 m per data unit
    terms = model._losses(batch)
    # ℓ_X in m²: 6 cm² = 6e-4 m²; ρ residual 2 cm⁻² = 2e4 m⁻², ℓ_ρ = 4e8 / 4; π unit-free.
    assert float(terms["recon"]) == pytest.approx(6e-4)
    assert float(terms["rho"]) == pytest.approx(1e8)
    assert float(terms["pi"]) == pytest.approx(1.0)
    raw, _ = _constant_model(alpha=0.5, objective_unit=None)
    raw.set_length_unit("cm")  # objective in the data's own unit: nothing rescaled
    assert float(raw._losses(batch)["recon"]) == pytest.approx(6.0)
    with pytest.raises(ValueError, match="unknown length unit 'inch'"):
        model.set_length_unit("inch")


def test_raw_rho_output_is_in_the_objectives_unit_by_hand():
    """standardize_spectrum=False (the authors'): ρ's raw output is the spectrum in m⁻²."""
    model, batch = _constant_model(alpha=0.5, standardize_spectrum=False)
    model.set_length_unit("cm")  # c = 0.01 m per cm
    # ρ_net emits (3, 2, 3, 4) m⁻² = (3, 2, 3, 4) · 1e-4 cm⁻² (1 m⁻² = 1e-4 cm⁻²).
    z = torch.zeros(1, 2, dtype=torch.float64)
    torch.testing.assert_close(
        model.latent_to_spectrum(z), torch.tensor([[3e-4, 2e-4, 3e-4, 4e-4]], dtype=torch.float64)
    )
    # λ = (1, 2, 3, 4) cm⁻² = (1, 2, 3, 4) · 1e4 m⁻²; ℓ_ρ = Σ (ρ − λ)² / k in m⁻⁴.
    by_hand = ((3 - 1e4) ** 2 + (2 - 2e4) ** 2 + (3 - 3e4) ** 2 + (4 - 4e4) ** 2) / 4
    assert float(model._losses(batch)["rho"]) == pytest.approx(by_hand, rel=1e-12)
    # Stored in metres: the same network sees the same numbers (data unit = objective unit).
    metres, _ = _constant_model(alpha=0.5, standardize_spectrum=False)
    metres.set_length_unit("m")
    torch.testing.assert_close(
        metres.latent_to_spectrum(z), torch.tensor([[3.0, 2.0, 3.0, 4.0]], dtype=torch.float64)
    )
    # Legacy checkpoints (rho_output_unit="data") read the raw output in cm⁻².
    legacy, _ = _constant_model(alpha=0.5, standardize_spectrum=False, rho_output_unit="data")
    legacy.set_length_unit("cm")
    torch.testing.assert_close(
        legacy.latent_to_spectrum(z), torch.tensor([[3.0, 2.0, 3.0, 4.0]], dtype=torch.float64)
    )
    assert float(legacy._losses(batch)["rho"]) == pytest.approx(1e8)  # (2 cm⁻² = 2e4 m⁻²)²/4


def test_batch_sum_by_hand():
    model, batch = _constant_model(alpha=0.5, batch_reduction="sum")
    two = {k: torch.cat([v, v]) for k, v in batch.items()}
    terms = model._losses(two)
    # Two identical shapes: per-shape means as before (6, 1, 1), ℓ = Σ_b (6 + 0.5 · 2) = 14.
    assert float(terms["recon"]) == pytest.approx(6.0)
    assert float(terms["loss"]) == pytest.approx(14.0)
    assert model.recon_weight(2) == 2.0 and model.spectral_weight(2) == pytest.approx(1.0)
    # Chamfer under "authors" is already the authors' batch reduction: "sum" changes nothing.
    pn = SpectralAutoencoder(**model_kwargs(pointnet=True, alpha=1e-4, batch_reduction="sum"))
    assert pn.recon_weight(16) == 1.0 and pn.spectral_weight(16) == pytest.approx(16e-4)
    with pytest.raises(ValueError, match="batch_reduction"):
        SpectralAutoencoder(**model_kwargs(batch_reduction="total"))


def test_weights_from_before_rho_output_unit_load_as_data_unit():
    old = SpectralAutoencoder(**model_kwargs(standardize_spectrum=False))
    state = {k: v for k, v in old.state_dict().items() if k != "raw_spectrum_in_objective_unit"}
    # What the checkpoint loaders do: build from the saved hyper-parameters, load the weights.
    model = SpectralAutoencoder(**model_kwargs(standardize_spectrum=False))
    assert model.hparams.rho_output_unit == "objective"
    model.load_state_dict(state)
    assert model.hparams.rho_output_unit == "data"
    model.set_length_unit("cm")
    z = torch.randn(3, 5)
    model.eval()
    with torch.no_grad():  # raw ρ read in cm⁻², as it was trained
        torch.testing.assert_close(model.latent_to_spectrum(z), model.rho(z))
    # New weights keep their unit through a save / load round trip.
    fresh = SpectralAutoencoder(**model_kwargs(standardize_spectrum=False))
    fresh.load_state_dict(
        SpectralAutoencoder(**model_kwargs(standardize_spectrum=False)).state_dict()
    )
    assert fresh.hparams.rho_output_unit == "objective"
    # Standardised ρ is unit-free: old weights keep the default.
    std = SpectralAutoencoder(**model_kwargs())
    std.load_state_dict({k: v for k, v in std.state_dict().items()
                         if k != "raw_spectrum_in_objective_unit"})  # fmt: skip
    assert std.hparams.rho_output_unit == "objective"


def _chamfer_pair():
    x = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]], dtype=torch.float64)
    y = torch.tensor([[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]], dtype=torch.float64)
    return x, y


def test_pointnet_chamfer_is_unsquared_by_default():
    x, y = _chamfer_pair()
    # x→y nearest distances 0, 1 (mean 0.5); y→x 0, 2 (mean 1)
    plain = SpectralAutoencoder(**model_kwargs(n=2, pointnet=True)).double()
    assert float(plain.reconstruction_error(x, y)) == pytest.approx(1.5)
    squared = SpectralAutoencoder(**model_kwargs(n=2, pointnet=True, chamfer_squared=True))
    assert float(squared.double().reconstruction_error(x, y)) == pytest.approx(0.5 + 2.0)
    # cm data, objective in m: unsquared Chamfer scales by c, squared by c².
    plain.set_length_unit("cm")
    squared.set_length_unit("cm")
    assert float(plain._recon_objective(x, y)) == pytest.approx(1.5e-2)
    assert float(squared._recon_objective(x, y)) == pytest.approx(2.5e-4)


def test_authors_pointnet_sums_spectral_terms_over_the_batch():
    # The authors' PointNet script averages the Chamfer term over the batch but sums the
    # spectral MSEs over it: per shape, α acts as α·B.
    model = SpectralAutoencoder(**model_kwargs(pointnet=True, alpha=1e-4))
    assert model.spectral_weight(16) == pytest.approx(16e-4)
    mean = SpectralAutoencoder(**model_kwargs(pointnet=True, alpha=1e-4, loss_reduction="mean"))
    assert mean.spectral_weight(16) == pytest.approx(1e-4)
    assert SpectralAutoencoder(**model_kwargs(alpha=1e-4)).spectral_weight(16) == 1e-4


def _updates(data, unit, objective_unit="m"):
    torch.manual_seed(0)
    model = SpectralAutoencoder(**model_kwargs(alpha=1e-2, objective_unit=objective_unit))
    model = model.double()
    model.set_shape_stats(data["vertices"])
    model.set_spectrum_stats(data["evals"])
    model.set_length_unit(unit)
    start = [p.detach().clone() for p in model.parameters()]
    # One SGD step is -lr × the full gradient, so equal updates mean equal gradients, hence
    # equal updates for any optimiser. (Adam is not used: the biases feeding a batch norm
    # get rounding-noise gradients that its sign-like step blows up to ±lr.)
    opt = torch.optim.SGD(model.parameters(), lr=1e-3)
    model.train()
    opt.zero_grad()
    model._losses(data)["loss"].backward()
    opt.step()
    return [p.detach() - s for p, s in zip(model.parameters(), start, strict=True)]


def test_same_shapes_in_cm_and_m_give_the_same_updates():
    """α ≠ 0: the spectral terms reach the encoder, so a unit-dependent objective would
    change the balance (with Adam too, since the terms share the encoder)."""
    metres = {
        key: v.double() if v.is_floating_point() else v
        for key, v in scaled_family(n_shapes=8).items()
    }
    metres["vertices"] = 0.1 * metres["vertices"]  # faces ~0.1 m
    metres["evals"] = metres["evals"] / 0.1**2
    cm = {**metres, "vertices": 100 * metres["vertices"], "evals": metres["evals"] / 100**2}
    du_m = _updates(metres, "m")
    du_cm = _updates(cm, "cm")
    scale = max(float(u.abs().max()) for u in du_m)
    for a, b in zip(du_m, du_cm, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-9 * scale)
    # Control: computed in the data's own unit the cm run trains another objective.
    du_raw = _updates(cm, "cm", objective_unit=None)
    diff = max(float((a - b).abs().max()) for a, b in zip(du_m, du_raw, strict=True))
    assert diff > 1e-3 * scale


def test_encoder_gradient_norms_match_autograd():
    torch.manual_seed(0)
    batch = scaled_family(n_shapes=4)
    model = SpectralAutoencoder(**model_kwargs(alpha=1e-2))
    terms = model._losses(batch)
    norms = model.encoder_gradient_norms(terms, batch_size=4)
    assert set(norms) == {"recon", "pi", "rho"}
    for name, weight in (("recon", 1.0), ("rho", 1e-2)):
        model.zero_grad()
        (weight * model._losses(batch)[name]).backward()
        expected = torch.sqrt(sum((p.grad**2).sum() for p in model.encoder.parameters()))
        torch.testing.assert_close(norms[name], expected, rtol=1e-4, atol=0)
    detached = SpectralAutoencoder(**model_kwargs(alpha=1e-2, detach_latent=True))
    norms = detached.encoder_gradient_norms(detached._losses(batch), batch_size=4)
    assert float(norms["recon"]) > 0
    assert float(norms["pi"]) == float(norms["rho"]) == 0.0  # a detached encoder gets nothing


def _tiny_file(path, **attrs):
    rng = np.random.default_rng(0)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return write_dataset(
        path,
        vertices=rng.normal(size=(4, 4, 3)),
        faces=faces,
        K=3,
        evals=np.sort(rng.uniform(1, 2, (4, 3)), axis=1),
        split=["train", "train", "val", "test"],
        attrs=attrs,
    )


def test_length_unit_attribute_roundtrip_and_fallback(tmp_path, caplog):
    with open_dataset(_tiny_file(tmp_path / "cm.h5", length_unit="cm")) as ds:
        assert ds.length_unit == "cm"
    with pytest.raises(ValueError, match="unknown length unit 'feet'"):
        _tiny_file(tmp_path / "bad.h5", length_unit="feet")
    legacy = _tiny_file(tmp_path / "legacy.h5")
    with open_dataset(legacy) as ds:
        assert ds.length_unit is None
    dm = SpectralDataModule(legacy, k=3)
    with caplog.at_level(logging.WARNING):
        assert dm.length_unit == "m"
    assert "declares no length_unit" in caplog.text
    with h5py.File(legacy, "r+") as f:
        f.attrs["units"] = "cm"  # the name ICT files used before the attribute existed
    with open_dataset(legacy) as ds:
        assert ds.length_unit == "cm"
    with h5py.File(legacy, "r+") as f:
        f.attrs["length_unit"] = "furlong"
    with pytest.raises(ValueError, match="legacy.h5: field '/@length_unit'"):
        open_dataset(legacy)
