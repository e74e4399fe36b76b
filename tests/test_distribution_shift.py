"""DistributionShiftTable: D(π(λ)), D(E(X)), NN and mean-shape errors per evaluation set."""

from __future__ import annotations

import json

import numpy as np
import pytest
import pytorch_lightning as pl
import torch

from helpers.models import linear_autoencoder
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.linear_model import write_linear_model
from spec2shape.data.store import write_dataset
from spec2shape.evaluation.shift import DistributionShiftTable, aggregate_shift_tables
from spec2shape.evaluation.tables import read_results_csv

N, C = 12, 5


def _file(path):
    rng = np.random.default_rng(3)
    mean, modes = rng.normal(size=(N, 3)), rng.normal(size=(C, N, 3))
    coef = rng.normal(size=(30, C))
    coef[24:] *= 3  # the "ood_wide" rows: a larger spread
    vertices = (mean + np.einsum("bc,cnd->bnd", coef, modes)).astype(np.float32)
    faces = np.stack([np.zeros(N - 2, int), np.arange(1, N - 1), np.arange(2, N)], axis=1)
    split = ["train"] * 16 + ["val"] * 4 + ["test"] * 4 + ["ood_wide"] * 6
    evals = np.sort(rng.uniform(1, 10, (30, 4)), axis=1)
    write_dataset(path, vertices=vertices, faces=faces, K=4, split=split, evals=evals,
                  factors={"w": coef}, attrs={"source": "test", "units": "cm"})  # fmt: skip
    write_linear_model(path, mean, modes, ["w"])
    return path, vertices, evals


def _err(pred, x):
    return float(((np.asarray(pred, np.float64) - x) ** 2).sum(-1).mean())


def test_table_rows_match_an_independent_computation(tmp_path):
    path, vertices, evals = _file(tmp_path / "d.h5")
    dm = SpectralDataModule(path, k=4, batch_size=4)
    model = linear_autoencoder("stored", C, n_vertices=N)
    table = DistributionShiftTable(output_dir=tmp_path / "out")
    trainer = pl.Trainer(max_epochs=1, callbacks=[table], logger=False, accelerator="cpu",
                         enable_progress_bar=False, enable_checkpointing=False,
                         enable_model_summary=False)  # fmt: skip
    trainer.fit(model, datamodule=dm)
    trainer.test(model, datamodule=dm)
    assert list(table.results) == ["test", "ood_wide"]
    train = vertices[:16].astype(np.float64)
    # Ridge: scikit-learn's, on the standardised spectrum, at the weight chosen on validation.
    from sklearn.linear_model import Ridge
    from sklearn.preprocessing import StandardScaler

    from spec2shape.evaluation.baselines import ShapeFromSpectrumBaselines

    weight = ShapeFromSpectrumBaselines.from_datamodule(dm).ridge.weight
    scaler = StandardScaler().fit(evals[:16])
    ridge = Ridge(alpha=weight).fit(scaler.transform(evals[:16]), train.reshape(16, -1))
    model.eval()
    for name, rows in (("test", slice(20, 24)), ("ood_wide", slice(24, 30))):
        x, lam = vertices[rows].astype(np.float64), evals[rows]
        res = table.results[name]
        # The stored model spans every shape: the decoder's own limit is zero.
        assert res["autoencoder"] < 1e-8
        assert res["mean_shape"] == pytest.approx(_err(train.mean(0)[None], x), rel=1e-9)
        nn = np.argmin(((lam[:, None] - evals[None, :16]) ** 2).sum(-1), axis=1)
        assert res["nn_spectrum"] == pytest.approx(_err(train[nn], x), rel=1e-9)
        ref = ridge.predict(scaler.transform(lam)).reshape(x.shape)
        assert res["ridge"] == pytest.approx(_err(ref, x), rel=1e-6)
        with torch.no_grad():
            ours = model.shape_from_spectrum(torch.as_tensor(lam, dtype=torch.float32))
        assert res["model"] == pytest.approx(_err(ours, x), rel=1e-5)
    cols, rows = read_results_csv(tmp_path / "out" / "evaluation" / "distribution_shift.csv")
    assert cols == ["test", "ood_wide"] and set(rows) == {"model", "autoencoder", "nn_spectrum",
                                                          "mean_shape", "ridge"}  # fmt: skip
    meta = json.loads((tmp_path / "out" / "evaluation" / "distribution_shift.json").read_text())
    assert meta["sets"] == {"test": 4, "ood_wide": 6} and meta["latent"] == "stored"
    assert meta["length_unit"] == "cm"  # the file's legacy "units" attribute, recorded

    # Two "seeds": mean ± std (ddof=1) per cell.
    other = tmp_path / "other" / "distribution_shift.csv"
    other.parent.mkdir()
    other.write_text("method,test,ood_wide\nmodel,1.0,3.0\nautoencoder,0,0\n"
                     "nn_spectrum,2,2\nmean_shape,4,4\n")  # fmt: skip
    _, agg, md = aggregate_shift_tables({"basis": [tmp_path / "out", other.parent]})
    mean, std, n = agg["basis / model"]["ood_wide"]
    both = [table.results["ood_wide"]["model"], 3.0]
    assert (
        n == 2
        and mean == pytest.approx(np.mean(both))
        and std == pytest.approx(np.std(both, ddof=1))
    )
    assert "| basis / D(π(λ)) |" in md


def test_unknown_split_is_named(tmp_path):
    table = DistributionShiftTable(splits=["test", "ood_nothing"])
    with pytest.raises(ValueError, match=r"\['ood_nothing'\].*--ood-identities"):
        table._sets(["train", "test"])
