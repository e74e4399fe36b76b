"""What the evaluation callbacks share: the datamodule attached to the trainer, the output
directory, the TensorBoard writer and small array helpers.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch

FULL = "full"


def attached_datamodule(trainer: pl.Trainer, who: str):
    dm = getattr(trainer, "datamodule", None)
    if dm is None or not hasattr(dm, "train_evals"):
        raise ValueError(
            f"{who} needs a SpectralDataModule attached to the trainer; call "
            "trainer.test(model, datamodule=dm) (or trainer.fit/validate with datamodule=dm)."
        )
    return dm


def has_rho(pl_module: pl.LightningModule) -> bool:
    return getattr(pl_module, "rho", None) is not None


def results_dir(trainer: pl.Trainer, output_dir: str | os.PathLike | None, sub: str) -> Path:
    base = Path(output_dir) if output_dir is not None else Path(trainer.default_root_dir)
    out = base / sub
    out.mkdir(parents=True, exist_ok=True)
    return out


def tensorboard_writer(trainer: pl.Trainer):
    """The SummaryWriter of the first TensorBoard logger, or None."""
    from pytorch_lightning.loggers import TensorBoardLogger

    for logger in trainer.loggers:
        if isinstance(logger, TensorBoardLogger):
            return logger.experiment
    return None


def in_chunks(fn, x, size: int) -> torch.Tensor:
    """``fn`` applied to row blocks of ``x`` (bounded memory), concatenated."""
    return torch.cat([fn(x[i : i + size]) for i in range(0, len(x), size)])


def to_3d(v: np.ndarray) -> np.ndarray:
    """Planar (n, 2) shapes get z = 0 so they can be written as meshes."""
    v = np.asarray(v, dtype=np.float64)
    return np.pad(v, ((0, 0), (0, 3 - v.shape[1]))) if v.shape[1] < 3 else v
