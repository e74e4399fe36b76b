"""The honest headline (issue 34): the closing lines of a test print D(π(λ)) beside the
training mean shape, NN by spectrum and ridge λ → X in one table with the unit, and say so
when ours does not beat the best of them; TensorBoard gets the baselines beside the
validation curve and a rendered figure of test shapes.

The numbers are checked against numpy computations that share no code with
``evaluation.summary`` / ``evaluation.baselines``, and against a family of shapes on which a
linear map of the spectrum is exact (ridge ≈ 0).
"""

from __future__ import annotations

import io
import logging
import re
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from pytorch_lightning.utilities.parsing import AttributeDict

from helpers.datasets import tiny_cfg
from helpers.spectra import sphere_eigenvalues
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.writer import write_dataset
from spec2shape.evaluation import summary
from spec2shape.evaluation.baselines import ShapeFromSpectrumBaselines
from spec2shape.evaluation.summary import baseline_errors, beat_sentence, metric_unit
from spec2shape.models import SpectralAutoencoder

SPLIT = ["train"] * 16 + ["val"] * 4 + ["test"] * 4
ICO = trimesh.creation.icosphere(subdivisions=1)


def _write(path, vertices, evals, unit="cm"):
    return write_dataset(
        path, vertices=vertices.astype(np.float32), faces=np.asarray(ICO.faces), K=evals.shape[1],
        split=SPLIT, evals=evals, attrs={"length_unit": unit, "source": "test"},
    )  # fmt: skip


@pytest.fixture(scope="module")
def spheres(tmp_path_factory):
    """24 spheres of random radius (cm), analytic spectra: λ ∝ 1/r², not linear in r."""
    radius = np.random.default_rng(3).uniform(0.7, 1.3, 24)
    vertices = radius[:, None, None] * np.asarray(ICO.vertices)[None]
    path = tmp_path_factory.mktemp("spheres") / "spheres.h5"
    return _write(path, vertices, sphere_eigenvalues(6, radius)), vertices, radius


@pytest.fixture(scope="module")
def linear(tmp_path_factory):
    """Shapes ``T + s·D`` whose eigenvalues are affine in s: λ → X is exactly linear."""
    rng = np.random.default_rng(4)
    s = rng.uniform(-1.0, 1.0, 24)
    direction = rng.normal(size=(len(ICO.vertices), 3))
    vertices = np.asarray(ICO.vertices)[None] + s[:, None, None] * direction[None]
    evals = np.arange(2.0, 8.0)[None] + s[:, None] * np.linspace(0.5, 1.0, 6)[None]
    path = tmp_path_factory.mktemp("linear") / "linear.h5"
    return _write(path, vertices, evals), vertices


def _mesh_model(recon="mse", **hp):
    model = SimpleNamespace(hparams=AttributeDict(recon=recon, chamfer_squared=False, **hp))
    model.reconstruction_error = lambda p, t: SpectralAutoencoder.reconstruction_error(model, p, t)
    return model


def _datamodule(path, k=4):
    dm = SpectralDataModule(path, k=k, batch_size=3)  # 4 test shapes: a partial last batch
    dm.setup()
    return dm


def _numpy_mean_shape_and_nn(vertices, evals, query_split="test"):
    """The mean-shape and NN errors by hand (plain numpy, per split of SPLIT)."""
    split = np.array(SPLIT)
    train, query = vertices[split == "train"], vertices[split == query_split]
    lam_train, lam_query = evals[split == "train"], evals[split == query_split]
    mean_shape = np.mean(np.sum((query - train.mean(axis=0)) ** 2, axis=-1), axis=-1).mean()
    dist = np.sqrt(((lam_query[:, None] - lam_train[None]) ** 2).sum(-1))
    nn = train[dist.argmin(axis=1)]
    return float(mean_shape), float(np.mean(np.sum((query - nn) ** 2, axis=-1), axis=-1).mean())


def test_baseline_errors_match_numpy_on_spheres(spheres):
    path, vertices, radius = spheres
    dm = _datamodule(path)
    evals = sphere_eigenvalues(6, radius)[:, :4]
    # float32 vertices as stored; the errors are means of their squared differences.
    mean_shape, nn = _numpy_mean_shape_and_nn(vertices.astype(np.float32).astype(float), evals)
    errors = baseline_errors(dm, _mesh_model(), "test")
    assert set(errors) == {"mean_shape", "nn_spectrum", "ridge"}
    assert errors["mean_shape"] == pytest.approx(mean_shape, rel=1e-5)
    assert errors["nn_spectrum"] == pytest.approx(nn, rel=1e-5)
    # λ ∝ 1/r² is not linear in r; the validation split picks the smallest ridge weight
    # (1e-8·N), i.e. least squares on [1, λ]: numpy's lstsq gives the same error.
    split, x = np.array(SPLIT), vertices.astype(np.float32).astype(float)
    design = np.c_[np.ones(24), evals]
    coef = np.linalg.lstsq(design[split == "train"], x[split == "train"].reshape(16, -1))[0]
    fit = (design[split == "test"] @ coef).reshape(4, -1, 3)
    ridge = np.mean(np.sum((fit - x[split == "test"]) ** 2, -1), -1).mean()
    assert errors["ridge"] == pytest.approx(ridge, rel=1e-3)
    assert errors["ridge"] < 0.2 * errors["mean_shape"]
    val_mean, val_nn = _numpy_mean_shape_and_nn(
        vertices.astype(np.float32).astype(float), evals, "val"
    )
    val = baseline_errors(dm, _mesh_model(), "val")
    assert val["mean_shape"] == pytest.approx(val_mean, rel=1e-5)
    assert val["nn_spectrum"] == pytest.approx(val_nn, rel=1e-5)


def test_summary_says_ours_does_not_beat_an_exact_linear_map(linear):
    path, vertices = linear
    dm = _datamodule(path)
    split = np.array(SPLIT)
    mean_shape = np.mean(
        np.sum((vertices[split == "test"] - vertices[split == "train"].mean(0)) ** 2, -1), -1
    ).mean()
    text = summary.test_summary({"test/sfs_error": 0.05}, dm, _mesh_model())
    print(text)
    assert "shape from spectrum, test split (4 shapes), mean squared vertex error in cm²:" in text
    assert re.search(r"ours D\(π\(λ\)\)\s+0\.05\n", text)
    assert re.search(rf"training mean shape\s+{mean_shape:.4g}\n", text)
    ridge = float(re.search(r"ridge λ → X\s+(\S+)\s+← best", text).group(1))
    assert ridge < 1e-8 * mean_shape  # the linear map is exact (up to its ridge shrinkage)
    assert "ours does not beat ridge λ → X (" in text
    assert re.search(r"cm² < 0\.05 cm²\): a linear map of the eigenvalues", text)


def test_summary_says_when_ours_beats_every_baseline(spheres):
    dm = _datamodule(spheres[0])
    text = summary.test_summary(
        {"test/sfs_error": 1e-9, "test/spectrum_error": 0.25}, dm, _mesh_model()
    )
    errors = baseline_errors(dm, _mesh_model(), "test")
    best = min(errors, key=errors.get)
    label = {"mean_shape": "training mean shape", "nn_spectrum": "NN by spectrum"}.get(
        best, "ridge λ → X"
    )
    assert (
        f"ours beats every baseline; the best of them is {label} "
        f"(1e-09 cm² < {errors[best]:.4g} cm²)."
    ) in text
    assert "← best" in text.splitlines()[2]  # ours' row is the best one
    assert "spectrum from shape ρ(E(X)): Σ_i |λ̂_i − λ_i| / λ_i = 0.25 (unit-free)" in text


def test_summary_reads_logged_baselines_and_names_every_loser():
    dm = SimpleNamespace(length_unit="m", split_sizes={"test": 200})
    metrics = {
        "test/sfs_error": 0.3296,
        "test/baseline/mean_shape": 0.3476,
        "test/baseline/nn_spectrum": 0.32,
        "test/baseline/ridge": 0.3231,
    }
    text = summary.test_summary(
        metrics, dm, _mesh_model()
    )  # no loaders: the logged values are used
    assert "test split (200 shapes)" in text
    assert (
        "ours does not beat NN by spectrum (0.32 m² < 0.3296 m²): answering with the training "
        "shape of the nearest spectrum does better; ridge λ → X (0.3231 m²) beats it too."
    ) in text


def test_beat_sentence_ties_and_digits():
    # Equal values are not a win; digits are added until two different values differ.
    assert (
        "(0.5 cm² = 0.5 cm²): answering every spectrum with the training mean shape does as well"
        in beat_sentence(0.5, {"mean_shape": 0.5}, "cm²")
    )
    assert "(0.1234558 m² < 0.1234562 m²)" in beat_sentence(0.1234562, {"ridge": 0.1234558}, "m²")
    assert beat_sentence(0.1, {}, "m²") is None


def test_metric_unit_per_reconstruction_metric():
    dm = SimpleNamespace(length_unit="cm")
    assert metric_unit(dm, _mesh_model()) == ("mean squared vertex error", "cm²")
    what, unit = metric_unit(dm, _mesh_model("chamfer"))
    assert unit == "cm" and what.startswith("symmetric Chamfer distance")
    squared = _mesh_model("chamfer")
    squared.hparams["chamfer_squared"] = True
    assert metric_unit(dm, squared)[1] == "cm²"


def test_points_baselines_answer_with_independent_clouds(tmp_path, spheres):
    _, vertices, radius = spheres
    idx = np.sort(np.random.default_rng(0).choice(len(ICO.vertices), 20, replace=False))
    path = write_dataset(
        tmp_path / "pts.h5", vertices=vertices.astype(np.float32), faces=np.asarray(ICO.faces),
        K=6, split=SPLIT, evals=sphere_eigenvalues(6, radius),
        points=vertices[:, idx].astype(np.float32), point_index=idx,
        attrs={"length_unit": "cm", "source": "test"},
    )  # fmt: skip
    dm = SpectralDataModule(path, k=4, mode="points", batch_size=3, points_from="vertices",
                            n_points=20)  # fmt: skip
    dm.setup()
    fitted = ShapeFromSpectrumBaselines.from_datamodule(dm)
    fixed = dm._datasets["train"].fixed
    assert fitted.cloud_index is not None and len(fitted.cloud_index) == 20
    assert not np.array_equal(fitted.cloud_index, fixed)
    row = int(dm.split_indices("train")[5])
    answer = fitted.predict(dm.split_evals("train")[5:6])["nn_spectrum"][0].numpy()
    np.testing.assert_array_equal(answer, vertices[row][fitted.cloud_index].astype(np.float32))
    errors = baseline_errors(dm, _mesh_model("chamfer"), "test", fitted)
    assert set(errors) == {"mean_shape", "nn_spectrum", "ridge"}
    assert all(v > 0 for v in errors.values())  # another cloud of any shape: never 0


def _mean_shape_error(dm, split):
    train, query = dm.split_shapes("train").astype(float), dm.split_shapes(split).astype(float)
    return float(np.mean(np.sum((query - train.mean(0)) ** 2, -1), -1).mean())


def test_training_closing_lines_tensorboard_baselines_and_figure(tiny, tmp_path, caplog):
    """A default training run: the closing table, val/baseline/* beside val/sfs_error at
    every validation epoch, test/baseline/*, and the rendered test figure, read back from
    the event file."""
    from PIL import Image
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from spec2shape.training import train

    caplog.set_level(logging.INFO)
    metrics = train(tiny_cfg(tiny, tmp_path, "trainer.max_epochs=3"))
    dm = _datamodule(tiny)
    expected_val, expected_test = _mean_shape_error(dm, "val"), _mean_shape_error(dm, "test")
    assert metrics["val/baseline/mean_shape"] == pytest.approx(expected_val, rel=1e-5)
    assert metrics["test/baseline/mean_shape"] == pytest.approx(expected_test, rel=1e-5)
    text = caplog.text
    assert "test split (4 shapes), mean squared vertex error in m²:" in text
    assert re.search(rf"ours D\(π\(λ\)\)\s+{metrics['test/sfs_error']:.4g}", text)
    assert re.search(rf"training mean shape\s+{expected_test:.4g}", text)
    assert "ours does not beat" in text or "ours beats every baseline" in text
    # The epoch lines leave the constant baselines out.
    epoch_lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("epoch ")]
    assert len(epoch_lines) == 3 and not any("val/baseline" in line for line in epoch_lines)

    acc = EventAccumulator(str(tmp_path / "tensorboard"), size_guidance={"images": 0})
    acc.Reload()
    curve = [e.step for e in acc.Scalars("val/sfs_error")]
    assert len(curve) == 3
    for row in ("mean_shape", "nn_spectrum", "ridge"):
        events = acc.Scalars(f"val/baseline/{row}")
        assert [e.step for e in events] == curve  # one value per validation epoch
        assert len({e.value for e in events}) == 1  # fitted once per fit
        assert events[0].value == pytest.approx(metrics[f"val/baseline/{row}"], rel=1e-6)
    assert acc.Scalars("test/baseline/ridge")[0].value == pytest.approx(
        metrics["test/baseline/ridge"], rel=1e-6
    )
    (image,) = acc.Images("test/shapes_from_spectrum")
    png = Image.open(io.BytesIO(image.encoded_image_string))
    assert png.size == (image.width, image.height) and min(png.size) > 300
    pixels = np.asarray(png.convert("RGB"), dtype=float)
    assert pixels.std() > 10  # something was drawn, not a blank canvas


def test_no_headline_callback_still_prints_the_baselines(tiny, tmp_path, caplog):
    from spec2shape.training import train

    caplog.set_level(logging.INFO)
    metrics = train(tiny_cfg(tiny, tmp_path, "trainer.max_epochs=1", "callbacks=none"))
    assert not any(k.startswith(("val/baseline", "test/baseline")) for k in metrics)
    expected = _mean_shape_error(_datamodule(tiny), "test")
    assert re.search(rf"training mean shape\s+{expected:.4g}", caplog.text)
    assert re.search(r"ridge λ → X\s+\d", caplog.text)


def test_apply_numbers_get_units_from_their_names():
    from spec2shape.apps.summary import number_units, with_units

    numbers = {
        "config": {"steps": 3, "shape_error": 1.0},  # settings: no units
        "shape_error": 0.19,
        "spectral_error_rho": 0.8,
        "output_vertices": 1022,  # a count: no unit
        "seconds_optimisation": 2.5,
        "evaluation": {
            "shape_error/result": {"mean": 0.1, "std": 0.02},
            "mean_error": {"ours": 0.013},
            "wins": {"pose_input": 3},
        },
    }
    units = number_units(numbers, "cm")
    assert units == {
        "shape_error": "cm²",
        "spectral_error_rho": "unit-free (Σ|Δλ|/λ)",
        "seconds_optimisation": "s",
        "evaluation.shape_error/result.mean": "cm²",
        "evaluation.shape_error/result.std": "cm²",
        "evaluation.mean_error.ours": "unit-free (geodesic / √area)",
    }
    assert number_units({"max_displacement": 0.3}, None) == {"max_displacement": "length unit"}
    recorded = with_units(numbers, "cm")
    assert recorded["length_unit"] == "cm" and recorded["units"] == units
    assert recorded["shape_error"] == 0.19  # the numbers themselves unchanged


def test_apply_summary_prints_numbers_with_units(tmp_path):
    import json

    from spec2shape.apps.summary import apply_summary, with_units

    mesh = tmp_path / "result.ply"
    mesh.write_text("ply")
    numbers = tmp_path / "numbers.json"
    numbers.write_text(json.dumps(with_units({"shape_error": 0.1911, "shape_error_nn": 0.1458},
                                             "cm")))  # fmt: skip
    text = apply_summary("shape_from_spectrum", [mesh, numbers])
    assert text.splitlines() == [
        "shape_from_spectrum: wrote 2 files",
        "numbers (numbers.json, lengths in cm):",
        "  shape_error     0.1911 cm²",
        "  shape_error_nn  0.1458 cm²",
        "files:",
        f"  {mesh}",
        f"  {numbers}",
    ]
