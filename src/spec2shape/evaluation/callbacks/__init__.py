"""Lightning callbacks that reproduce the paper's evaluation (one module each).

* :class:`ShapeFromSpectrumTable` — Table 1: shape-from-spectrum error of ``D(π(λ))`` and of
  the nearest-neighbour-spectrum baseline, at full resolution and for every resolution
  variant of the dataset (super-resolution protocol: the input is the spectrum of the
  decimated mesh, the target the full-resolution ground truth of ``variant.source_index``).
* :class:`SpectrumEstimationCurves` — Fig. 11: cumulative relative eigenvalue error of
  spectra estimated from point clouds, by ρ(E(X)), by NN in latent space and by the
  axiomatic point-cloud Laplacians (Belkin et al. 2009; local triangulation).
* :class:`ReconstructionMetrics` — both errors accumulated with torchmetrics during
  validation and logged once per epoch.
* :class:`HeadlineBaselines` — the baselines D(π(λ)) has to beat (mean shape, NN, ridge) as
  ``val/baseline/*`` scalars beside ``val/sfs_error`` and ``test/baseline/*``, and a rendered
  figure of test shapes (ground truth / D(π(λ)) / NN) in TensorBoard.
* :class:`RunRecord` — appends the run's provenance and Table-1 numbers to a committed
  results CSV (``callbacks=[default,evaluation,record]``).
* :class:`EpochLog` — one ``logging`` line per training epoch with its metrics (file logs
  keep the epochs whichever progress bar is installed).

The first three run in ``trainer.test`` / ``trainer.validate`` with a
:class:`~spec2shape.data.datamodules.SpectralDataModule` attached to the trainer
(``trainer.test(model, datamodule=dm)``), and are what ``src/eval.py`` uses.
"""

from spec2shape.evaluation.callbacks.epoch_log import EpochLog
from spec2shape.evaluation.callbacks.headline import HeadlineBaselines
from spec2shape.evaluation.callbacks.reconstruction import ReconstructionMetrics
from spec2shape.evaluation.callbacks.record import RunRecord
from spec2shape.evaluation.callbacks.shape_from_spectrum import ShapeFromSpectrumTable
from spec2shape.evaluation.callbacks.spectrum_curves import (
    SpectrumEstimationCurves,
    plot_cumulative_curves,
)

__all__ = ["EpochLog", "ShapeFromSpectrumTable", "SpectrumEstimationCurves"]
__all__ += ["HeadlineBaselines", "ReconstructionMetrics", "RunRecord"]
__all__ += ["plot_cumulative_curves"]
