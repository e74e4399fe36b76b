"""Run directories as ``src/train.py`` leaves them, for code that loads trained runs.

``<root>/checkpoints/last.ckpt`` and ``<root>/.hydra/config.yaml`` whose data section points
at ``<root>/<data_name>`` through ``${paths.data_dir}`` (as the real configs do).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch
import trimesh
from omegaconf import OmegaConf

from helpers.models import tiny_model
from helpers.spectra import sphere_eigenvalues
from spec2shape.data.store import write_dataset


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


def write_sphere_run(root: Path, k: int = 4, latent: int = 3):
    """A trained-run directory over 8 spheres (42 vertices, analytic spectra, 6 train / 2 test).

    Returns ``(root, data path, model)``; the model (untrained, eval mode) is the checkpoint's.
    """
    ico = trimesh.creation.icosphere(subdivisions=1)
    radius = np.linspace(0.7, 1.3, 8)
    data = write_dataset(
        root / "spheres.h5",
        vertices=radius[:, None, None] * ico.vertices[None],
        faces=ico.faces,
        K=k,
        split=["train"] * 6 + ["test"] * 2,
        evals=sphere_eigenvalues(k, radius),
    )
    torch.manual_seed(0)
    model = tiny_model(n=len(ico.vertices), k=k, latent=latent)
    model.set_shape_stats(torch.as_tensor(radius[:, None, None] * ico.vertices[None]).float())
    save_run(root, model, "spheres.h5", k, batch_size=2)
    return root, data, model.eval()
