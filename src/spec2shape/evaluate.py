"""``evaluate(cfg)``: restore a trained run from its checkpoint and run the evaluation callbacks.

Behind ``python src/eval.py ckpt_path=… [data=…]`` (``conf/eval.yaml``).

Config restoration. The model is rebuilt from the checkpoint alone
(``load_from_checkpoint``: its hyper-parameters hold the full network configs), so a
``model.<key>=…`` override cannot be honoured and is refused with a ``ConfigError`` (only
``model._target_``, the class to load when the run's config is gone, is read). The data
config is the training run's, restored by :meth:`TrainedRun.data_config` from
``.hydra/config.yaml`` in the checkpoint's run directory (``<run>/checkpoints/x.ckpt`` →
``<run>``) — so the model is tested on the data it was trained for — unless the eval
command line selects a data config (``data=ict_face``) or ``data_from=config``. The command
line is read as Hydra parsed it; its ``data.<key>=…`` values are applied on top of either
config, and its ``paths.<key>=…`` values (a moved data directory) replace the run's. In the
restored config every interpolation (``${paths.…}``, ``${seed}``) resolves against the
training run's saved values; ``data.k`` is the checkpoint's k.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import hydra.utils
import pytorch_lightning as pl
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from omegaconf import DictConfig, OmegaConf, open_dict

from spec2shape.errors import ConfigError, InputError
from spec2shape.runs.checkpoints import TrainedRun, find_run_config, load_trained

log = logging.getLogger(__name__)

__all__ = ["evaluate", "find_run_config"]

DATA_FROM = ("auto", "run", "config")


def _command_line_overrides() -> list[Override]:
    """This Hydra job's command-line overrides, parsed by Hydra (empty outside a Hydra app)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    return parse_overrides(HydraConfig.get().overrides.task)


def parse_overrides(overrides: list[str]) -> list[Override]:
    """Command-line override strings as Hydra parses them (``key_or_group``, ``value()``…)."""
    return OverridesParser.create().parse_overrides(overrides=list(overrides))


# What eval.py reads from the model section: the class to load when the run's config is gone.
MODEL_KEYS_USED = ("_target_",)


def _refuse_model_overrides(overrides: list[Override]) -> None:
    """``model.<key>=…`` cannot change a trained model: refuse it instead of ignoring it."""
    for o in overrides:
        key = o.key_or_group
        if key.startswith("model.") and key[len("model.") :] not in MODEL_KEYS_USED:
            raise ConfigError(
                f"eval.py uses the checkpoint's model; {key} cannot be changed at evaluation "
                f"— retrain, or drop the override ({o.input_line})."
            )


def _restore_data(cfg: DictConfig, trained: TrainedRun, overrides: list[Override]) -> None:
    """Replace ``cfg.data`` by the training run's data config where the policy says so.

    ``data=<name>`` on the command line (or ``data_from=config``) keeps the eval config's
    data; otherwise the run's is restored by :meth:`TrainedRun.data_config`, with the
    command line's ``data.<key>=…`` values (as composed into ``cfg``) applied on top.
    """
    data_from = cfg.get("data_from", "auto")
    if data_from not in DATA_FROM:
        raise ConfigError(f"data_from must be one of {DATA_FROM}, got {data_from!r}.")
    group_chosen = any(o.key_or_group == "data" and o.package is None for o in overrides)
    use_run = data_from == "run" or (data_from == "auto" and not group_chosen)
    if not use_run:
        return
    if trained.run_config is None or "data" not in trained.run_config:
        if data_from == "run":
            raise ConfigError(
                f"data_from=run but no .hydra/config.yaml with a data section was found next "
                f"to {cfg.ckpt_path}; pass data=<config> (and data.path=...) instead."
            )
        log.warning(
            "no training config found for %s: using the eval config's data (%s)",
            cfg.ckpt_path,
            cfg.data.get("_target_"),
        )
        return
    data_keys, path_keys = (
        {
            o.key_or_group[len(section) + 1 :]: OmegaConf.select(cfg, o.key_or_group)
            for o in overrides
            if o.key_or_group.startswith(section + ".") and not o.is_delete()
        }
        for section in ("data", "paths")
    )
    for key, value in data_keys.items():
        log.info("data override kept on the restored config: data.%s=%s", key, value)
    with open_dict(cfg):
        cfg.data = trained.data_config(paths=path_keys, rebuild_missing=True, **data_keys)


def evaluate(cfg: DictConfig, overrides: list[str] | None = None) -> dict[str, float]:
    """Evaluate a checkpoint with the configured callbacks in ``trainer.test``.

    Parameters
    ----------
    cfg : DictConfig
        The ``conf/eval.yaml`` config: ``ckpt_path`` (required), ``data``, ``model`` (only
        ``_target_`` is used: the class to load), ``callbacks``, ``logger``, ``trainer``,
        ``seed``, ``data_from`` (``auto`` | ``run`` | ``config``). Modified in place (the
        restored data config, ``model.k``).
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
    FileNotFoundError
        Missing checkpoint.
    ValueError
        Unreadable checkpoint, or data whose k differs from the model's.
    ConfigError
        A ``model.<key>`` override (the model is the checkpoint's), or a bad ``data_from``.
    """
    from spec2shape.config import instantiate_collection
    from spec2shape.evaluation.summary import test_summary

    if not str(cfg.get("ckpt_path") or ""):
        raise ConfigError("ckpt_path is required: pass ckpt_path=<run dir>/checkpoints/<name>.ckpt")
    parsed = _command_line_overrides() if overrides is None else parse_overrides(overrides)
    _refuse_model_overrides(parsed)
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

    _restore_data(cfg, trained, parsed)
    with open_dict(cfg):
        # The model section serves interpolations only (${model.k}): the checkpoint's values.
        cfg.model = OmegaConf.merge(cfg.model, {"k": k, "_target_": target})
    datamodule = hydra.utils.instantiate(cfg.data)
    if int(datamodule.k) != k:
        raise InputError(
            f"data.k={datamodule.k} but the checkpoint {ckpt} was trained with k={k}; drop the "
            "data.k override (it follows model.k)."
        )
    datamodule.prepare_data()
    datamodule.setup("test")
    trained.check_data(datamodule)  # another dataset's vertex count: refused, not a size error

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
