"""train.py's resume path and its log (issue 14): a bad ``ckpt_path`` fails before any work
with the file named, and Lightning's cloud-service tip is not printed."""

from __future__ import annotations

import logging

import pytest

from helpers.datasets import tiny_cfg
from spec2shape.training import train


@pytest.mark.parametrize(
    "content, error, match",
    [
        (None, FileNotFoundError, r"missing\.ckpt'? does not exist"),
        (
            b"not a checkpoint at all",
            ValueError,
            r"bad\.ckpt is not a PyTorch checkpoint.*ckpt_path=<run dir>",
        ),
    ],
)
def test_resume_from_a_bad_checkpoint_names_the_file(tiny, tmp_path, content, error, match):
    ckpt = tmp_path / ("missing.ckpt" if content is None else "bad.ckpt")
    if content is not None:
        ckpt.write_bytes(content)
    cfg = tiny_cfg(tiny, tmp_path / "run", "test=false", f"ckpt_path={ckpt}")
    with pytest.raises(error, match=match):
        train(cfg)
    assert not (tmp_path / "run" / "checkpoints").exists()  # failed before training started


def test_no_cloud_logging_tip(tiny, tmp_path, caplog):
    caplog.set_level(logging.INFO)
    train(tiny_cfg(tiny, tmp_path, "trainer.max_epochs=1", "test=false", "callbacks=none"))
    assert "GPU available" in caplog.text  # Lightning's other rank-zero messages still show
    assert "pypi.org/project/litlogger" not in caplog.text and "Tip:" not in caplog.text


def test_summary_prints_the_nn_baseline_hand_computed():
    """Without the Table-1 callback the summary computes the NN row itself."""
    from types import SimpleNamespace

    import numpy as np
    import torch
    from pytorch_lightning.utilities.parsing import AttributeDict

    from spec2shape.evaluation.summary import test_summary
    from spec2shape.models import SpectralAutoencoder

    n = 4
    model = SimpleNamespace(hparams=AttributeDict(recon="mse"))
    model.reconstruction_error = lambda p, t: SpectralAutoencoder.reconstruction_error(model, p, t)
    dm = SimpleNamespace(
        length_unit="cm",
        train_shapes=lambda: np.stack([np.zeros((n, 3)), np.ones((n, 3))]),
        train_evals=lambda: np.array([[1.0, 2.0], [3.0, 4.0]]),
        # Nearest spectrum of the test shape is the second training shape (all ones).
        test_dataloader=lambda: [
            {"vertices": torch.full((1, n, 3), 0.5), "evals": torch.tensor([[2.9, 4.1]])}
        ],
    )
    text = test_summary({"test/sfs_error": 0.1}, dm, model)
    assert "D(π(λ)): 0.1 cm²" in text
    assert "NN baseline (training shape of the nearest spectrum), same metric: 0.75 cm²" in text


def test_summary_prints_the_table1_baselines_and_the_ridge_verdict():
    from types import SimpleNamespace

    from pytorch_lightning.utilities.parsing import AttributeDict

    from spec2shape.evaluation.summary import test_summary

    model = SimpleNamespace(hparams=AttributeDict(recon="mse"))
    dm = SimpleNamespace(length_unit="cm")
    metrics = {
        "test/sfs_error": 0.1,
        "test/sfs_table/full/model": 0.1,
        "test/sfs_table/full/nn_spectrum": 0.3,
        "test/sfs_table/full/ridge": 0.08,
        "test/sfs_table/full/mean_shape": 0.5,
    }
    text = test_summary(metrics, dm, model)
    assert (
        "Table 1, full resolution: ours 0.1 cm², NN (spectrum) 0.3 cm², ridge λ → X 0.08 cm², "
        "mean shape 0.5 cm²" in text
    )
    assert "ours does NOT beat the linear map" in text
    metrics["test/sfs_table/full/ridge"] = 0.2
    assert "ours beats the linear map" in test_summary(metrics, dm, model)
