"""``evaluate(cfg)``: restore a trained run from its checkpoint and run the evaluation callbacks.

Behind ``python src/eval.py ckpt_path=… [data=…]`` (``conf/eval.yaml``).

Config restoration. The model is rebuilt from the checkpoint alone
(``load_from_checkpoint``: its hyper-parameters hold the full network configs), so a
``model.<key>=…`` override cannot be honoured and is refused with a ``ConfigError`` (only
``model._target_``, the class to load when the run's config is gone, is read). The data
config is the training run's, restored by :meth:`spec2shape.runs.run.Run.data_config` from
the run directory's ``.hydra/config.yaml`` — so the model is tested on the data it was trained
for — unless the eval command line selects a data config (``data=ict_face``) or
``data_from=config``. The command line's overrides are collected by
:class:`~spec2shape.runs.run.RunOverrides` (the collector apply and explore use too): its
``data.<key>=…`` values are applied on top of either config, its ``paths.<key>=…`` values (a
moved data directory) replace the run's. Every interpolation (``${paths.…}``, ``${seed}``)
resolves against the training run's saved values; ``data.k`` is the checkpoint's k.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import hydra.utils
import pytorch_lightning as pl
from omegaconf import DictConfig, OmegaConf, open_dict

from spec2shape.errors import ConfigError
from spec2shape.runs.run import RunOverrides, open_run

log = logging.getLogger(__name__)

__all__ = ["evaluate"]

DATA_FROM = ("auto", "run", "config")
# What eval.py reads from the model section: the class to load when the run's config is gone.
MODEL_KEYS_USED = ("_target_",)


def _refuse_model_overrides(overrides: RunOverrides) -> None:
    """``model.<key>=…`` cannot change a trained model: refuse it instead of ignoring it."""
    for line in overrides.model:
        key = line.lstrip("+~").split("=")[0]
        if key[len("model.") :] not in MODEL_KEYS_USED:
            raise ConfigError(
                f"eval.py uses the checkpoint's model; {key} cannot be changed at evaluation "
                f"— retrain, or drop the override ({line})."
            )


def _data_section(cfg: DictConfig, overrides: RunOverrides, has_run_data: bool):
    """The data config eval uses instead of the run's, or None (the run's, restored).

    ``data=<name>`` on the command line (or ``data_from=config``) keeps the eval config's
    data; ``data_from=run`` insists on the run's.
    """
    data_from = cfg.get("data_from", "auto")
    if data_from not in DATA_FROM:
        raise ConfigError(f"data_from must be one of {DATA_FROM}, got {data_from!r}.")
    use_run = data_from == "run" or (data_from == "auto" and not overrides.data_group)
    if use_run and has_run_data:
        return None
    if use_run and data_from == "run":
        raise ConfigError(
            f"data_from=run but no .hydra/config.yaml with a data section was found next "
            f"to {cfg.ckpt_path}; pass data=<config> (and data.path=...) instead."
        )
    if use_run:
        log.warning(
            "no training config found for %s: using the eval config's data (%s)",
            cfg.ckpt_path,
            cfg.data.get("_target_"),
        )
    # Resolved here, against the eval config (its ${seed}, ${paths.…}); k is the model's.
    return OmegaConf.create(OmegaConf.to_container(cfg.data, resolve=True))


def evaluate(cfg: DictConfig, overrides: list[str] | None = None) -> dict[str, float]:
    """Evaluate a checkpoint with the configured callbacks in ``trainer.test``.

    Parameters
    ----------
    cfg : DictConfig
        The ``conf/eval.yaml`` config: ``ckpt_path`` (required), ``data``, ``model`` (only
        ``_target_`` is used: the class to load), ``callbacks``, ``logger``, ``trainer``,
        ``seed``, ``data_from`` (``auto`` | ``run`` | ``config``). Modified in place (the
        data config used, ``model.k``).
    overrides : list of str, optional
        The command-line overrides ``cfg`` was composed with; default: this Hydra job's
        (``python src/eval.py …``). Pass them when composing with Hydra's compose API.

    Returns
    -------
    dict of str to float
        The test metrics: the model's own ``test/…`` values and those the callbacks log
        (``test/sfs_table/<column>/<row>``, ``test/spectrum_error/<set>/<method>``).

    Raises
    ------
    ConfigError
        No ``ckpt_path``, a ``model.<key>`` override (the model is the checkpoint's), a bad
        ``data_from``, a ``data.k`` that is not the model's.
    MissingFileError, InputError
        A missing or unreadable checkpoint, a dataset of another vertex count.
    """
    from spec2shape.config import instantiate_collection
    from spec2shape.evaluation.summary import test_summary

    collected = RunOverrides.collect(cfg, overrides)
    _refuse_model_overrides(collected)
    if cfg.get("seed") is not None:
        pl.seed_everything(int(cfg.seed), workers=True)
    run = open_run(cfg.get("ckpt_path"), overrides=collected, model_class=cfg.model.get("_target_"))
    run.data_section = _data_section(
        cfg, collected, run.config is not None and "data" in run.config
    )
    target = f"{type(run.model).__module__}.{type(run.model).__qualname__}"
    datamodule = run.datamodule("test", rebuild_missing=True)
    with open_dict(cfg):
        cfg.data = run.data_config(rebuild_missing=True)
        # The model section serves interpolations only (${model.k}): the checkpoint's values.
        cfg.model = OmegaConf.merge(cfg.model, {"k": run.k, "_target_": target})

    callbacks = instantiate_collection(cfg.get("callbacks"), "callbacks")
    loggers = instantiate_collection(cfg.get("logger"), "logger")
    trainer: pl.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False
    )
    out_dir = Path(trainer.default_root_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, out_dir / "eval_config.yaml", resolve=False)
    log.info("evaluating %s on %s; outputs in %s", run.ckpt_path, cfg.data.get("path"), out_dir)
    with warnings.catch_warnings():
        # Lightning asks for the training callbacks (ModelCheckpoint) when ckpt_path is given;
        # testing needs none of them. ckpt_path is passed so the weights are exactly the
        # checkpoint's and trainer.ckpt_path is recorded in the results.
        warnings.filterwarnings("ignore", message=".*callbacks used to create the checkpoint")
        trainer.test(run.model, datamodule=datamodule, ckpt_path=str(run.ckpt_path))
    metrics = {name: float(v) for name, v in trainer.callback_metrics.items()}
    log.info("%s", test_summary(metrics, datamodule, run.model))
    return metrics
