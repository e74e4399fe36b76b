"""``trainer=ddp`` actually run: ``trainer=ddp_cpu``, two CPU processes (gloo, loopback).

``src/train.py`` is started as a user would (Lightning's launcher re-runs it for rank 1),
trains two epochs on the tiny sphere file of ``test_training`` and validates each epoch on
4 shapes, 2 per rank. The validation metrics logged by rank 0 must then be the means over
all 4 shapes — the torchmetrics states (``ReconstructionMetrics``) and the
``sync_dist`` logs summed / averaged over both ranks — which the test recomputes by hand in
one process from the final checkpoint (the checkpoint is written after the last
validation, with the weights it used). Rank 0's own 2 shapes give a different mean, so an
unsynchronised metric fails. Finally the DDP checkpoint resumes in a single process.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from helpers.datasets import ROOT, read_csv_metrics, tiny_cfg, write_tiny_dataset
from spec2shape.evaluation.metrics import per_shape_squared_error
from spec2shape.runs import open_run
from spec2shape.training import train

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not torch.distributed.is_available() or not torch.distributed.is_gloo_available(),
        reason="torch.distributed with gloo is needed",
    ),
]


def test_ddp_two_cpu_processes_sync_metrics_and_resume(tmp_path):
    data = write_tiny_dataset(tmp_path / "tiny.h5")
    run = tmp_path / "ddp"
    cmd = [
        sys.executable, str(ROOT / "src" / "train.py"), "trainer=ddp_cpu",
        "trainer.max_epochs=2",
        "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
        "trainer.log_every_n_steps=1", f"data.path={data}", "data.batch_size=8",
        "model.k=4", "logger=csv", "test=false", "~callbacks.mesh_logger",
        "+callbacks.recon._target_=spec2shape.evaluation.callbacks.ReconstructionMetrics",
        f"hydra.run.dir={run}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MASTER_ADDR": "127.0.0.1"}
    env.pop("MASTER_PORT", None)  # Lightning picks a free port
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-4000:]
    out = res.stdout + res.stderr
    assert "distributed_backend=gloo" in out and "All distributed processes registered" in out

    ckpt = run / "checkpoints" / "last.ckpt"
    state = torch.load(ckpt, weights_only=False)
    # 16 training shapes, 8 per rank, batch 8: one optimiser step per epoch (4 in one process).
    assert state["epoch"] == 1 and state["global_step"] == 2

    rows = [r for r in read_csv_metrics(run) if r.get("val/shape_from_spectrum_error")]
    last = rows[-1]
    assert int(last["epoch"]) == 1

    # By hand, one process: the last epoch's weights on all 4 validation shapes.
    trained = open_run(ckpt)
    dm = trained.datamodule("fit")
    errors, rank0 = [], []
    with torch.no_grad():
        for batch in dm.val_dataloader():
            pred = trained.model.shape_from_spectrum(batch["evals"])
            errors.append(per_shape_squared_error(pred, batch["vertices"]))
    errors = torch.cat(errors).double()
    assert errors.numel() == 4
    rank0 = errors[0::2]  # DistributedSampler(shuffle=False): rank 0 gets rows 0 and 2
    expected = float(errors.mean())
    assert not np.isclose(float(rank0.mean()), expected, rtol=1e-3)  # the test can tell
    assert float(last["val/shape_from_spectrum_error"]) == pytest.approx(expected, rel=1e-5)
    assert float(last["val/sfs_error"]) == pytest.approx(expected, rel=1e-5)

    # The DDP checkpoint resumes in a single process and continues the epoch count.
    resumed = tmp_path / "resumed"
    cfg = tiny_cfg(data, resumed, "trainer.max_epochs=3", "test=false", "callbacks=none",
                   f"ckpt_path={ckpt}")  # fmt: skip
    metrics = train(cfg)
    assert np.isfinite(metrics["val/sfs_error"])
    epochs = {int(r["epoch"]) for r in read_csv_metrics(resumed) if r["epoch"]}
    assert epochs == {2}
