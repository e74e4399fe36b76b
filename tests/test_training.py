"""End-to-end tests of spec2shape.training.train and src/train.py on a tiny dataset file."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from helpers.datasets import ROOT, read_csv_metrics, tiny_cfg, write_tiny_dataset
from spec2shape.training import train


def test_train_logs_checkpoints_and_metrics(tiny, tmp_path):
    cfg = tiny_cfg(tiny, tmp_path, "trainer.max_epochs=3", "callbacks.mesh_logger.every_n_epochs=1")
    metrics = train(cfg)
    for key in ("train/loss", "val/recon", "val/pi", "val/rho", "val/sfs_error",
                "val/spectrum_error", "test/sfs_error", "test/spectrum_error"):  # fmt: skip
        assert np.isfinite(metrics[key]), key
    assert cfg.model.n_vertices == 42 and cfg.model.dim == 3  # taken from the data
    ckpts = {p.name for p in (tmp_path / "checkpoints").iterdir()}
    assert "last.ckpt" in ckpts and any(n.startswith("epoch_") for n in ckpts)
    # last.ckpt is the final state even when the last epoch is not the best one.
    assert torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)["epoch"] == 2
    # TensorBoard: scalars per loss term and the decoded meshes of the MeshLogger.
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tmp_path / "tensorboard"), size_guidance={"tensors": 0})
    acc.Reload()
    assert {"val/sfs_error", "train/recon", "train/loss_step", "val/rho"} <= set(
        acc.Tags()["scalars"]
    )
    mesh_tags = set(acc.Tags()["tensors"])
    assert {"shapes/0/target_VERTEX", "shapes/0/target_FACE"} <= mesh_tags
    assert "shapes/2/from_spectrum_VERTEX" in mesh_tags


@pytest.mark.slow
def test_resume_continues_epochs_exactly(tiny, tmp_path):
    straight = tmp_path / "straight"
    train(tiny_cfg(tiny, straight, "trainer.max_epochs=4", "test=false", "callbacks=none"))
    first = tmp_path / "first"
    train(tiny_cfg(tiny, first, "trainer.max_epochs=2", "test=false"))
    resumed = tmp_path / "resumed"
    ckpt = first / "checkpoints" / "last.ckpt"
    train(tiny_cfg(tiny, resumed, "trainer.max_epochs=4", "test=false", f"ckpt_path={ckpt}"))
    epochs = {int(r["epoch"]) for r in read_csv_metrics(resumed) if r["epoch"]}
    assert epochs == {2, 3}  # continues after the two finished epochs
    last = torch.load(resumed / "checkpoints" / "last.ckpt", weights_only=False)
    assert last["epoch"] == 3 and last["global_step"] == 4 * 2  # 16 train shapes / batch 8
    # Optimizer state, BN statistics and data order restored: the resumed run ends with
    # the same epoch loss as four epochs trained in one go.
    a = [r for r in read_csv_metrics(straight) if r.get("train/loss_epoch")]
    b = [r for r in read_csv_metrics(resumed) if r.get("train/loss_epoch")]
    assert len(a) == 4 and len(b) == 2
    assert float(b[-1]["train/loss_epoch"]) == pytest.approx(
        float(a[-1]["train/loss_epoch"]), rel=1e-5
    )


def test_no_rho_run_has_no_spectrum_outputs(tiny, tmp_path):
    metrics = train(tiny_cfg(tiny, tmp_path, "trainer.max_epochs=1", "model.use_rho=false",
                             "callbacks=none"))  # fmt: skip
    assert "val/sfs_error" in metrics and "val/rho" not in metrics
    assert "val/spectrum_error" not in metrics


def test_k_mismatch_is_an_error(tiny, tmp_path):
    with pytest.raises(ValueError, match=r"model.k=4 but data.k=3"):
        train(tiny_cfg(tiny, tmp_path, "data.k=3", "callbacks=none"))


def test_diverging_loss_stops_with_message(tmp_path):
    # Coordinates of 1e20: the squared reconstruction error overflows float32 to inf.
    path = write_tiny_dataset(tmp_path / "huge.h5", scale=1e20)
    # The sanity validation step meets it first.
    with pytest.raises(
        FloatingPointError, match=r"in val at epoch 0, batch 0: term\(s\) \{'recon': inf"
    ):
        train(tiny_cfg(path, tmp_path / "out", "trainer.max_epochs=1", "callbacks=none"))


@pytest.mark.slow
def test_multirun_over_k_one_run_per_value(tiny, tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [
        sys.executable, str(ROOT / "src" / "train.py"), "-m", "model.k=2,4",
        f"data.path={tiny}", "data.batch_size=8", "trainer.max_epochs=1",
        "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
        "logger=csv", "callbacks=none", "test=false", f"hydra.sweep.dir={sweep}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    runs = sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert [p.name for p in runs] == ["0", "1"]
    for run, k in zip(runs, (2, 4), strict=True):
        assert f"model.k={k}" in (run / ".hydra" / "overrides.yaml").read_text()
        rows = list(csv.DictReader(open(run / "csv" / "metrics.csv")))
        assert any(r.get("val/sfs_error") for r in rows)


def test_file_log_has_one_line_per_epoch_whatever_the_progress_bar(tiny, tmp_path):
    """src/train.py with the default callbacks and the progress bar on (rich is installed with
    the test extras, so Lightning shows its RichProgressBar): the Hydra file log still has one
    line per epoch, with the epoch's logged metrics."""
    pytest.importorskip("rich")
    run = tmp_path / "run"
    cmd = [
        sys.executable, str(ROOT / "src" / "train.py"), f"data.path={tiny}",
        "data.batch_size=8", "model.k=4", "trainer.max_epochs=2",
        "trainer.enable_progress_bar=true", "logger=csv", "test=false",
        f"hydra.run.dir={run}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    lines = [line for line in (run / "train.log").read_text().splitlines() if "epoch_log" in line]
    assert [line.split("] - ")[-1].split(":")[0] for line in lines] == ["epoch 1/2", "epoch 2/2"]
    csv_rows = read_csv_metrics(run)
    for name, column in [("val/sfs_error", "val/sfs_error"), ("train/loss", "train/loss_epoch")]:
        rows = [float(r[column]) for r in csv_rows if r.get(column)]
        logged = [float(line.split(f"{name} ")[1].split(",")[0].split(" ")[0]) for line in lines]
        np.testing.assert_allclose(logged, rows, rtol=1e-3)
