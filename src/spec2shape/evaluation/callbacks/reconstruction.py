"""Shape-from-spectrum and spectrum errors accumulated with torchmetrics during validation and
logged once per epoch.
"""

from __future__ import annotations

import pytorch_lightning as pl
import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.evaluation.callbacks.common import has_rho
from spec2shape.evaluation.metrics import (
    ShapeFromSpectrumError,
    SpectrumError,
)


class ReconstructionMetrics(pl.Callback):
    """Shape-from-spectrum and spectrum errors accumulated over each validation epoch.

    Logs ``<prefix>/shape_from_spectrum_error`` (``D(π(λ))`` vs the batch shapes) and, for
    models with ρ, ``<prefix>/spectrum_error`` (ρ(E(X)) vs λ), both means over all
    validation shapes on all processes (torchmetrics states, summed across ranks).

    Parameters
    ----------
    prefix : str
        Logging namespace (``"val"``).
    """

    def __init__(self, prefix: str = "val"):
        super().__init__()
        self.prefix = prefix
        self.sfs = ShapeFromSpectrumError()
        self.spec = SpectrumError()

    def on_validation_epoch_start(self, trainer, pl_module) -> None:
        self.sfs = self.sfs.to(pl_module.device)
        self.spec = self.spec.to(pl_module.device)
        self.sfs.reset()
        self.spec.reset()

    def on_validation_batch_end(
        self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0
    ):
        x, lam = batch_shapes(batch)[0], batch["evals"]
        with torch.no_grad():
            self.sfs.update(pl_module.shape_from_spectrum(lam), x)
            if has_rho(pl_module):
                self.spec.update(pl_module.spectrum_from_shape(x), lam)

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        if trainer.world_size == 1 and int(self.sfs.count) == 0:
            return  # no validation batches this epoch
        pl_module.log(f"{self.prefix}/shape_from_spectrum_error", self.sfs.compute().float())
        if has_rho(pl_module):
            pl_module.log(f"{self.prefix}/spectrum_error", self.spec.compute().float())
