"""``evaluate(cfg)``: restore a trained run from its checkpoint and run the evaluation callbacks.

Behind ``python src/eval.py ckpt_path=… [data=…]`` (``conf/eval.yaml``).

Config restoration. The model is rebuilt from the checkpoint alone
(``load_from_checkpoint``: its hyper-parameters hold the full network configs). The data
config is taken from the training run's saved Hydra config — ``.hydra/config.yaml`` in the
checkpoint's run directory (``<run>/checkpoints/x.ckpt`` → ``<run>``) — so the model is tested
on the data it was trained for, unless the eval command line selects a data config
(``data=ict_face``) or ``data_from=config``; ``data.<key>=…`` overrides on the command line are
applied on top of either. Interpolations in the restored data config (``${paths.data_dir}``,
``${model.k}``) resolve against the eval run, whose ``model.k`` is set to the checkpoint's.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import hydra.utils
import pytorch_lightning as pl
from omegaconf import DictConfig, OmegaConf, open_dict

from spec2shape.runs.checkpoints import find_run_config, load_trained

log = logging.getLogger(__name__)

__all__ = ["evaluate", "find_run_config"]

DATA_FROM = ("auto", "run", "config")


def _command_line_overrides() -> list[str]:
    """This Hydra job's command-line overrides (empty outside a Hydra app)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    return list(HydraConfig.get().overrides.task)


def _restore_data(cfg: DictConfig, run_cfg: DictConfig | None, overrides: list[str]) -> None:
    """Replace ``cfg.data`` by the training run's data config where the policy says so."""
    data_from = cfg.get("data_from", "auto")
    if data_from not in DATA_FROM:
        raise ValueError(f"data_from must be one of {DATA_FROM}, got {data_from!r}.")
    group_chosen = any(o.split("=", 1)[0].lstrip("+~") == "data" for o in overrides)
    use_run = data_from == "run" or (data_from == "auto" and not group_chosen)
    if not use_run:
        return
    if run_cfg is None or "data" not in run_cfg:
        if data_from == "run":
            raise ValueError(
                f"data_from=run but no .hydra/config.yaml with a data section was found next "
                f"to {cfg.ckpt_path}; pass data=<config> (and data.path=...) instead."
            )
        log.warning(
            "no training config found for %s: using the eval config's data (%s)",
            cfg.ckpt_path,
            cfg.data.get("_target_"),
        )
        return
    data = run_cfg.data.copy()
    # Re-apply command-line data.<key>=value overrides on top of the restored config.
    for o in overrides:
        key, _, value = o.partition("=")
        key = key.lstrip("+~")
        if key.startswith("data.") and "=" in o:
            OmegaConf.update(data, key[len("data.") :], OmegaConf.select(cfg, key), merge=False)
            log.info("data override kept on the restored config: %s=%s", key, value)
    with open_dict(cfg):
        cfg.data = data


def evaluate(cfg: DictConfig) -> dict[str, float]:
    """Evaluate a checkpoint with the configured callbacks in ``trainer.test``.

    Parameters
    ----------
    cfg : DictConfig
        The ``conf/eval.yaml`` config: ``ckpt_path`` (required), ``data``, ``model`` (only
        ``_target_`` is used: the class to load), ``callbacks``, ``logger``, ``trainer``,
        ``seed``, ``data_from`` (``auto`` | ``run`` | ``config``). Modified in place (the
        restored data config, ``model.k``).

    Returns
    -------
    dict of str to float
        The test metrics: the model's own ``test/…`` values and those the callbacks log
        (``test/sfs_table/<column>/<row>``, ``test/spectrum_error/<set>/<method>``).

    Raises
    ------
    FileNotFoundError
        Missing checkpoint.
    ValueError
        Unreadable checkpoint, or data whose k differs from the model's.
    """
    from spec2shape.config import instantiate_collection
    from spec2shape.evaluation.summary import test_summary

    if not str(cfg.get("ckpt_path") or ""):
        raise ValueError("ckpt_path is required: pass ckpt_path=<run dir>/checkpoints/<name>.ckpt")
    if cfg.get("seed") is not None:
        pl.seed_everything(int(cfg.seed), workers=True)

    # The run's own model class when its config is found, else the eval config's.
    fallback = None if find_run_config(cfg.ckpt_path) else cfg.model.get("_target_")
    trained = load_trained(cfg.ckpt_path, model_class=fallback)
    ckpt, run_cfg, model = trained.ckpt_path, trained.run_config, trained.model
    if run_cfg is not None:
        log.info("training config restored from %s", find_run_config(ckpt))
    target = f"{type(model).__module__}.{type(model).__qualname__}"
    k = trained.k

    _restore_data(cfg, run_cfg, _command_line_overrides())
    with open_dict(cfg):
        # The model section serves interpolations only (${model.k}): the checkpoint's values.
        cfg.model = OmegaConf.merge(cfg.model, {"k": k, "_target_": target})
    datamodule = hydra.utils.instantiate(cfg.data)
    if int(datamodule.k) != k:
        raise ValueError(
            f"data.k={datamodule.k} but the checkpoint {ckpt} was trained with k={k}; drop the "
            "data.k override (it follows model.k)."
        )
    datamodule.prepare_data()

    callbacks = instantiate_collection(cfg.get("callbacks"), "callbacks")
    loggers = instantiate_collection(cfg.get("logger"), "logger")
    trainer: pl.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False
    )
    out_dir = Path(trainer.default_root_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, out_dir / "eval_config.yaml", resolve=False)
    log.info("evaluating %s on %s; outputs in %s", ckpt, cfg.data.get("path"), out_dir)
    with warnings.catch_warnings():
        # Lightning asks for the training callbacks (ModelCheckpoint) when ckpt_path is given;
        # testing needs none of them. ckpt_path is passed so the weights are exactly the
        # checkpoint's and trainer.ckpt_path is recorded in the results.
        warnings.filterwarnings("ignore", message=".*callbacks used to create the checkpoint")
        trainer.test(model, datamodule=datamodule, ckpt_path=str(ckpt))
    metrics = {name: float(v) for name, v in trainer.callback_metrics.items()}
    log.info("%s", test_summary(metrics, datamodule, model))
    return metrics
