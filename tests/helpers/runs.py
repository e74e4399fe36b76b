"""Test helper: leave a directory as ``src/train.py`` does, for code that loads trained runs.

``<root>/checkpoints/last.ckpt`` and ``<root>/.hydra/config.yaml`` whose data section points
at ``<root>/<data_name>`` through ``${paths.data_dir}`` (as the real configs do).
"""

from __future__ import annotations

from pathlib import Path

import pytorch_lightning as pl
from omegaconf import OmegaConf


def save_run(root: Path, model, data_name: str, k: int, trainer=None, **data) -> Path:
    """Write the checkpoint of ``model`` (via ``trainer``, else a fresh one) and the config."""
    if trainer is None:
        trainer = pl.Trainer(max_steps=0, logger=False, enable_checkpointing=False)
        trainer.strategy.connect(model)
    (root / "checkpoints").mkdir()
    trainer.save_checkpoint(root / "checkpoints" / "last.ckpt")
    cfg = {
        "paths": {"data_dir": str(root)},
        "model": {"_target_": "spec2shape.models.spectral_ae.SpectralAutoencoder", "k": k},
        "data": {
            "_target_": "spec2shape.data.datamodules.SpectralDataModule",
            "path": "${paths.data_dir}/" + data_name,
            "k": "${model.k}",
            **data,
        },
    }
    (root / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.create(cfg), root / ".hydra" / "config.yaml")
    return root / "checkpoints" / "last.ckpt"
