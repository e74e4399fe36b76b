"""TensorBoard visualisation of decoded shapes during training."""

from __future__ import annotations

import logging

import pytorch_lightning as pl
import torch
from pytorch_lightning.loggers import TensorBoardLogger

from spec2shape.data.batch import batch_shapes

log = logging.getLogger(__name__)

__all__ = ["MeshLogger"]


class MeshLogger(pl.Callback):
    """Every ``every_n_epochs`` validation epochs, write a few shapes of the first
    validation batch to TensorBoard (``SummaryWriter.add_mesh``, "Mesh" tab):

    * ``shapes/<i>/target`` — ground truth (once),
    * ``shapes/<i>/reconstruction`` — ``D(E(X))``,
    * ``shapes/<i>/from_spectrum`` — ``D(π(λ))``.

    Meshes get the datamodule's ``faces`` when the batch is in mesh mode; point-cloud
    batches (or a datamodule without shared faces) are written as point clouds. Planar
    (d = 2) shapes are embedded at z = 0.

    Parameters
    ----------
    every_n_epochs : int
        Logging period in epochs (>= 1).
    n_shapes : int
        Number of shapes of the first validation batch to show.
    """

    def __init__(self, every_n_epochs: int = 10, n_shapes: int = 3):
        super().__init__()
        if every_n_epochs < 1 or n_shapes < 1:
            raise ValueError(
                f"every_n_epochs and n_shapes must be >= 1, got {every_n_epochs}, {n_shapes}."
            )
        self.every_n_epochs, self.n_shapes = int(every_n_epochs), int(n_shapes)
        self._targets_logged = False

    @staticmethod
    def _writer(trainer: pl.Trainer):
        for logger in trainer.loggers:
            if isinstance(logger, TensorBoardLogger):
                return logger.experiment
        return None

    @staticmethod
    def _as_3d(x: torch.Tensor) -> torch.Tensor:
        x = x.detach().float().cpu()
        return torch.nn.functional.pad(x, (0, 3 - x.shape[-1])) if x.shape[-1] < 3 else x

    def on_validation_batch_end(
        self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0
    ) -> None:
        if (
            batch_idx != 0
            or dataloader_idx != 0
            or trainer.sanity_checking
            or trainer.current_epoch % self.every_n_epochs != 0
        ):
            return
        writer = self._writer(trainer)
        if writer is None:
            return
        x, kind = batch_shapes(batch)
        x, mesh_mode = x[: self.n_shapes], kind == "mesh"
        lam = batch["evals"][: self.n_shapes]
        faces = getattr(getattr(trainer, "datamodule", None), "faces", None) if mesh_mode else None
        faces_t = None if faces is None else torch.as_tensor(faces, dtype=torch.int64)[None]
        with torch.no_grad():
            shown = {
                "reconstruction": pl_module(x),
                "from_spectrum": pl_module.shape_from_spectrum(lam),
            }
        if not self._targets_logged:
            shown["target"] = x
            self._targets_logged = True
        for name, shapes in shown.items():
            for i, verts in enumerate(self._as_3d(shapes)):
                use_faces = faces_t if faces_t is not None and len(verts) == len(x[i]) else None
                writer.add_mesh(
                    f"shapes/{i}/{name}",
                    vertices=verts[None],
                    faces=use_faces,
                    global_step=trainer.global_step,
                )
