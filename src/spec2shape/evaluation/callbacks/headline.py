"""The baselines D(π(λ)) has to beat, in TensorBoard: beside the validation curve, and test
shapes rendered beside ours.

:class:`HeadlineBaselines` (in the default training callbacks and in ``callbacks=evaluation``)

* fits the shape-from-spectrum baselines once per fit
  (:class:`~spec2shape.evaluation.baselines.ShapeFromSpectrumBaselines`: training mean shape,
  NN by spectrum, ridge λ → X) and scores them on the validation split with the model's own
  metric (:func:`~spec2shape.evaluation.summary.baseline_errors`, the metric of
  ``val/sfs_error``); logs them as ``val/baseline/<row>`` at every validation epoch, so the
  scalars tab draws flat lines the curve of ``val/sfs_error`` has to get below;
* at test end logs ``test/baseline/<row>`` (read by the closing lines,
  :func:`~spec2shape.evaluation.summary.test_summary`) and adds a figure of the first
  ``n_shapes`` test shapes (rows) as ground truth / D(π(λ)) / NN by spectrum (columns),
  coloured by the distance to the ground truth in mesh mode (``test/shapes_from_spectrum``,
  TensorBoard's images tab; rendered by :mod:`spec2shape.evaluation.render`).

Only the rank-0 process computes and logs.
"""

from __future__ import annotations

import logging

import numpy as np
import pytorch_lightning as pl
import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import BASELINE_LABELS, ShapeFromSpectrumBaselines
from spec2shape.evaluation.callbacks.common import (
    attached_datamodule,
    tensorboard_writer,
    to_3d,
)
from spec2shape.evaluation.summary import baseline_errors, metric_unit

log = logging.getLogger(__name__)

__all__ = ["HeadlineBaselines"]

FIGURE_TAG = "test/shapes_from_spectrum"


class HeadlineBaselines(pl.Callback):
    """Baseline scalars beside ``val/sfs_error`` and a test-shape figure (module docstring).

    Parameters
    ----------
    n_shapes : int
        Test shapes in the figure (0: no figure).
    """

    def __init__(self, n_shapes: int = 3):
        super().__init__()
        if n_shapes < 0:
            raise InputError(f"HeadlineBaselines: n_shapes must be >= 0, got {n_shapes}.")
        self.n_shapes = int(n_shapes)
        self.val_errors: dict[str, float] | None = None
        self.test_errors: dict[str, float] = {}
        self._baselines: ShapeFromSpectrumBaselines | None = None

    def _fitted(self, trainer) -> ShapeFromSpectrumBaselines:
        if self._baselines is None:
            dm = attached_datamodule(trainer, "HeadlineBaselines")
            self._baselines = ShapeFromSpectrumBaselines.from_datamodule(dm)
        return self._baselines

    def on_fit_start(self, trainer, pl_module) -> None:
        self._baselines, self.val_errors = None, None  # once per fit

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        if trainer.sanity_checking or not trainer.is_global_zero:
            return
        if self.val_errors is None:
            dm = attached_datamodule(trainer, "HeadlineBaselines")
            self.val_errors = baseline_errors(dm, pl_module, "val", self._fitted(trainer))
            what, unit = metric_unit(dm, pl_module)
            if self.val_errors:
                log.info(
                    "validation baselines (val/baseline/*, %s in %s, as val/sfs_error): %s",
                    what,
                    unit,
                    ", ".join(f"{BASELINE_LABELS[r]} {v:.4g}" for r, v in self.val_errors.items()),
                )
        for row, value in self.val_errors.items():
            pl_module.log(f"val/baseline/{row}", value, on_epoch=True, rank_zero_only=True)

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        dm = attached_datamodule(trainer, "HeadlineBaselines")
        baselines = self._fitted(trainer)
        self.test_errors = baseline_errors(dm, pl_module, "test", baselines)
        for row, value in self.test_errors.items():
            pl_module.log(f"test/baseline/{row}", value, rank_zero_only=True)
        writer = tensorboard_writer(trainer)
        if writer is not None and self.n_shapes:
            fig = self.figure(dm, pl_module, baselines)
            if fig is not None:
                writer.add_figure(FIGURE_TAG, fig, global_step=trainer.global_step)

    def figure(self, dm, pl_module, baselines: ShapeFromSpectrumBaselines):
        """The first ``n_shapes`` test shapes: ground truth / D(π(λ)) / NN (a Figure), or
        None without test shapes."""
        from spec2shape.evaluation.render import Panel, panel_figure

        loader = dm.test_dataloader()
        batch = next(iter(loader), None) if loader else None
        if batch is None:
            return None
        x, kind = batch_shapes(batch)
        x, evals = x[: self.n_shapes], batch["evals"][: self.n_shapes]
        with torch.no_grad():
            ours = pl_module.shape_from_spectrum(evals.to(pl_module.device)).cpu().to(x)
        nn = baselines.predict(evals)["nn_spectrum"].to(x)
        errors = {
            "ours": pl_module.reconstruction_error(ours, x),
            "nn": pl_module.reconstruction_error(nn, x),
        }
        mesh = kind == "mesh"
        faces = getattr(dm, "faces", None) if mesh else None
        what, unit = metric_unit(dm, pl_module)
        panels = []
        for j, row in enumerate(batch["index"][: self.n_shapes].tolist()):
            target = to_3d(x[j].numpy())
            panels.append(Panel(f"ground truth (file row {row})", target, faces))
            for tag, title, shape in (("ours", "D(π(λ))", ours), ("nn", "NN by spectrum", nn)):
                v = to_3d(shape[j].numpy())
                dist = np.linalg.norm(v - target, axis=1) if mesh else None
                err = float(errors[tag][j])
                panels.append(Panel(f"{title}: {err:.3g} {unit}", v, faces, values=dist))
        return panel_figure(
            panels,
            ncols=3,
            title=f"test shapes: ground truth, D(π(λ)), NN by spectrum ({what} in {unit})",
            value_label=f"distance to ground truth ({getattr(dm, 'length_unit', '')})",
        )
