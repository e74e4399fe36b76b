"""One ``logging`` line per training epoch with its metrics, whatever progress bar is shown.

Lightning's progress bar writes to the terminal only: with ``tqdm`` its final refresh of an
epoch survives in a redirected stderr, but as soon as ``rich`` is installed (the test extras
pull it in) Lightning switches to ``RichProgressBar`` and a log file keeps nothing of the
epochs. :class:`EpochLog` logs through :mod:`logging` instead, so the Hydra run's
``<task>.log`` (and any handler) gets, after each training epoch (validation included)::

    epoch 12/100: train/loss 0.0132, val/sfs_error 0.0458, val/rho 0.0121 (2.1 s)

The metrics are the trainer's ``callback_metrics`` (epoch-level values; ``*_step`` entries,
the ``hp/`` copies for TensorBoard's hparams tab and the constant ``val/baseline/*`` lines of
:class:`~spec2shape.evaluation.callbacks.HeadlineBaselines`, logged once when computed, are
skipped, ``*_epoch`` ones shown under their plain name), sorted by name; only the rank-0
process logs.
"""

from __future__ import annotations

import logging
import time

import pytorch_lightning as pl

from spec2shape.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["EpochLog"]


class EpochLog(pl.Callback):
    """Log ``epoch <n>/<max>: <metric> <value>, … (<seconds> s)`` after every ``every_n_epochs``.

    Parameters
    ----------
    every_n_epochs : int
        Log every n-th epoch (and the last one).
    """

    def __init__(self, every_n_epochs: int = 1):
        if every_n_epochs < 1:
            raise InputError(f"every_n_epochs must be >= 1, got {every_n_epochs}.")
        self.every_n_epochs = int(every_n_epochs)
        self._start = time.perf_counter()

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._start = time.perf_counter()

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        epoch, last = trainer.current_epoch + 1, trainer.max_epochs
        if not trainer.is_global_zero or trainer.sanity_checking:
            return
        if epoch % self.every_n_epochs and epoch != last:
            return
        log.info("%s", self.line(trainer, epoch, time.perf_counter() - self._start))

    @staticmethod
    def line(trainer: pl.Trainer, epoch: int, seconds: float) -> str:
        """The epoch's line (see the module docstring)."""
        metrics, values = trainer.callback_metrics, []
        for name in sorted(metrics):
            base = name.removesuffix("_epoch")  # on_step + on_epoch: name, name_step, name_epoch
            if (
                name.endswith("_step")
                or name.startswith(("hp/", "val/baseline/"))
                or (base != name and base in metrics)
            ):
                continue
            if getattr(metrics[name], "numel", lambda: 1)() == 1:
                values.append(f"{base} {float(metrics[name]):.4g}")
        total = trainer.max_epochs if trainer.max_epochs and trainer.max_epochs > 0 else "?"
        return f"epoch {epoch}/{total}: {', '.join(values) or 'no metrics'} ({seconds:.1f} s)"
