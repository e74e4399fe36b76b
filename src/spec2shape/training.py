"""Training driver behind ``src/train.py``: config → datamodule, model, trainer → metrics.

Data-derived sizes. The model's ``n_vertices`` (vertices in mesh mode, points in point-cloud
mode) and ``dim`` are ``???`` in ``conf/model/*.yaml``; :func:`train` sets them from the
datamodule before instantiating the model, so its sub-network configs (which interpolate
``${..n_vertices}``) and its saved hyper-parameters hold the real values. ``k`` goes the
other way: it is a model option and ``conf/train.yaml`` sets ``data.k: ${model.k}``; a
mismatch (e.g. a command-line ``data.k=…``) is an error. A ``latent_dim`` of ``null``
(``model=ict_basis``, ``model=smal_params``) is the latent size of the model stored in the
file, as the decoder class reads it (``latent_dim_from_data``).
"""

from __future__ import annotations

import logging

import hydra.utils
import pytorch_lightning as pl
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from pytorch_lightning.loggers import TensorBoardLogger

from spec2shape.config import instantiate_collection
from spec2shape.errors import ConfigError
from spec2shape.evaluation.summary import test_summary
from spec2shape.models.hooks import LatentSizedByData
from spec2shape.runs.checkpoints import read_checkpoint

log = logging.getLogger(__name__)

__all__ = ["optimized_metric", "train"]


def _not_a_cloud_tip(record: logging.LogRecord) -> bool:
    """Drop Lightning's advertisement of its cloud services (litlogger / litmodels tips)."""
    return not str(record.msg).startswith("💡 Tip: For seamless cloud")


# Lightning logs these tips through its rank-zero loggers on every Trainer construction.
for _name in ("pytorch_lightning.utilities.rank_zero", "lightning_fabric.utilities.rank_zero"):
    logging.getLogger(_name).addFilter(_not_a_cloud_tip)


def _set_model_sizes(cfg: DictConfig, datamodule) -> None:
    mode = getattr(datamodule, "mode", "mesh")
    sizes = {
        "n_vertices": datamodule.n_points if mode == "points" else datamodule.n_vertices,
        "dim": datamodule.dim,
    }
    if sizes["n_vertices"] is None:
        raise ValueError(
            f"data ({cfg.data.get('path')}): the datamodule has no fixed number of "
            f"{'points' if mode == 'points' else 'vertices'} per shape; set data.n_points "
            "(point-cloud mode) or use a dataset whose shapes share connectivity (mesh mode)."
        )
    with open_dict(cfg):
        for key, value in sizes.items():
            if OmegaConf.is_missing(cfg.model, key):
                cfg.model[key] = int(value)
            elif cfg.model[key] != value:
                raise ValueError(
                    f"model.{key}={cfg.model[key]} but the dataset has {key}={value}; leave "
                    f"model.{key} at ??? so that it is taken from the data."
                )
    if "latent_dim" in cfg.model and (
        OmegaConf.is_missing(cfg.model, "latent_dim") or cfg.model.latent_dim is None
    ):
        # A latent given by the data (the coefficients of the file's stored linear model, the
        # SMAL parameters): the decoder class reads its size from the file.
        decoder = hydra.utils.get_class(cfg.model.decoder._target_)
        if not issubclass(decoder, LatentSizedByData):
            raise ValueError(
                f"model.latent_dim=null needs a decoder whose latent is given by the data "
                f"(model=ict_basis, model=smal_params); {cfg.model.decoder._target_} is not."
            )
        with open_dict(cfg):
            cfg.model.latent_dim = int(decoder.latent_dim_from_data(datamodule.path))
    if int(cfg.model.k) != int(datamodule.k):
        raise ValueError(
            f"model.k={cfg.model.k} but data.k={datamodule.k}; set model.k only (data.k "
            "follows it via ${model.k} in conf/train.yaml)."
        )


def train(cfg: DictConfig) -> dict[str, float]:
    """Train (and optionally test) a model from a composed Hydra config.

    Parameters
    ----------
    cfg : DictConfig
        The config of ``conf/train.yaml`` (keys ``data``, ``model``, ``trainer``,
        ``callbacks``, ``logger``, ``seed``, ``num_threads``, ``train``, ``test``,
        ``ckpt_path``). Modified in
        place: ``model.n_vertices`` and ``model.dim`` are filled in from the data.

    Returns
    -------
    dict of str to float
        The trainer's final metrics (``train/…``, ``val/…`` after fitting, ``test/…`` after
        testing).

    Raises
    ------
    FileNotFoundError, ValueError
        ``ckpt_path`` (resume) missing, truncated or not a Lightning checkpoint
        (:func:`spec2shape.runs.checkpoints.read_checkpoint`), checked before anything else.
    """
    ckpt_path = cfg.get("ckpt_path") if cfg.get("train", True) else None
    if ckpt_path:
        # Fail before any work, naming the file and the fix (missing, truncated, foreign).
        read_checkpoint(ckpt_path)
    if cfg.get("seed") is not None:
        pl.seed_everything(int(cfg.seed), workers=True)
    if cfg.get("num_threads") is not None:
        torch.set_num_threads(int(cfg.num_threads))
    log.info("torch CPU threads: %d", torch.get_num_threads())

    log.info("Instantiating datamodule <%s>", cfg.data._target_)
    datamodule = hydra.utils.instantiate(cfg.data)
    datamodule.prepare_data()
    datamodule.setup("fit")
    _set_model_sizes(cfg, datamodule)

    log.info("Instantiating model <%s>", cfg.model._target_)
    model = hydra.utils.instantiate(cfg.model)
    callbacks = instantiate_collection(cfg.get("callbacks"), "callbacks")
    loggers = instantiate_collection(cfg.get("logger"), "logger")
    log.info("Instantiating trainer <%s>", cfg.trainer._target_)
    trainer: pl.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False
    )
    tb_dirs = [lg.log_dir for lg in loggers if isinstance(lg, TensorBoardLogger)]
    for tb_dir in tb_dirs:
        log.info("TensorBoard logs: %s  (view: tensorboard --logdir %s)", tb_dir, tb_dir)

    metrics: dict[str, float] = {}
    if cfg.get("train", True):
        if ckpt_path:
            log.info("Resuming from %s", ckpt_path)
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt_path)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    if cfg.get("test", False):
        # The monitored checkpoint callback holds the best model (the "last" one has none).
        best = next((cb.best_model_path for cb in trainer.checkpoint_callbacks if cb.monitor), "")
        if best:
            log.info("Best-validation checkpoint: %s", best)
        which = cfg.get("test_ckpt", "last")
        if which not in ("last", "best"):
            raise ValueError(f"test_ckpt must be 'last' or 'best', got {which!r}.")
        if which == "best" and not best:
            log.warning("no best checkpoint: testing the current weights")
        # "last": the weights after the final epoch (fixed-epoch evaluation, the protocol of
        # the paper's tables); "best": the best-validation checkpoint.
        ckpt = best if which == "best" and best else None
        log.info("Testing %s", ckpt or f"the weights after epoch {trainer.current_epoch}")
        trainer.test(model, datamodule=datamodule, ckpt_path=ckpt)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
        log.info("%s", test_summary(metrics, datamodule, model))
    for tb_dir in tb_dirs:
        log.info("TensorBoard logs written to %s", tb_dir)
    return metrics


def optimized_metric(cfg: DictConfig, metrics: dict[str, float]) -> float | None:
    """The value of ``cfg.optimized_metric`` (``hparams_search=…``) in ``metrics``, else None.

    What ``src/train.py`` returns to a Hydra sweeper (Optuna minimises it).

    Raises
    ------
    ConfigError
        ``optimized_metric`` names a metric the run did not log.
    """
    name = cfg.get("optimized_metric")
    if not name:
        return None
    if name not in metrics:
        raise ConfigError(
            f"optimized_metric={name} was not logged by this run; choose one of "
            f"{sorted(metrics)} (e.g. optimized_metric=val/sfs_error)."
        )
    return float(metrics[name])
