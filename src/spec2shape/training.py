"""Training driver behind ``src/train.py``: config → datamodule, model, trainer → metrics.

Data-derived sizes. The model's ``n_vertices`` (vertices in mesh mode, points in point-cloud
mode) and ``dim`` are ``???`` in ``conf/model/*.yaml``; :func:`train` sets them from the
datamodule before instantiating the model, so its sub-network configs (which interpolate
``${..n_vertices}``) and its saved hyper-parameters hold the real values. ``k`` goes the
other way: it is a model option and ``conf/train.yaml`` sets ``data.k: ${model.k}``; a
mismatch (e.g. a command-line ``data.k=…``) is an error. A ``latent_dim`` of ``null``
(``model=ict_basis``, ``model=smal_params``) is the latent size of the model stored in the
file, as the decoder class reads it (``latent_dim_from_data``).

Checks before work. ``model.k``, ``data.batch_size`` and the epoch budget are checked
before any data is read or generated (:func:`spec2shape.config.check_int`):
``trainer.max_epochs`` must be an integer >= 1 — Lightning's ``-1`` ("train forever") is
refused, since a run that never ends is only ever a typo here; ``max_epochs: null`` is
accepted only with a ``trainer.max_steps`` >= 1.

Interruption. SIGTERM (a scheduler's kill, ``kill <pid>``) and SIGINT (Ctrl-C) during
fitting save the current step to ``<run>/checkpoints/last.ckpt``
(:class:`InterruptCheckpoint`) and exit with status 128 + the signal number (143, 130);
the log names the checkpoint and the command that resumes it. Resuming
(``ckpt_path=<run>/checkpoints/last.ckpt``) continues the same run directory
(``conf/train.yaml``: ``hydra.run.dir`` from :func:`spec2shape.config.resume_dir`), so
checkpoints, ``train.log`` and the TensorBoard run stay in one place, and ``global_step``
continues from the saved one. A normal end logs the same two lines.
"""

from __future__ import annotations

import contextlib
import logging
import shlex
import signal
import sys
from pathlib import Path

import hydra.utils
import pytorch_lightning as pl
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from pytorch_lightning.loggers import TensorBoardLogger

from spec2shape.config import (
    check_accelerator,
    check_bool,
    check_bool_options,
    check_float,
    check_int,
    check_run_options,
    instantiate_collection,
)
from spec2shape.errors import ConfigError, InputError
from spec2shape.evaluation.summary import test_summary
from spec2shape.models.hooks import LatentSizedByData
from spec2shape.runs.checkpoints import read_checkpoint

log = logging.getLogger(__name__)

__all__ = [
    "InterruptCheckpoint",
    "check_resume",
    "check_resume_model",
    "check_train_config",
    "optimized_metric",
    "train",
]


class InterruptCheckpoint(pl.Callback):
    """Save the current step to ``<dirpath>/last.ckpt`` when SIGTERM or SIGINT stop fitting.

    Lightning turns SIGTERM into a ``SIGTERMException`` after the running batch and Ctrl-C
    into a ``KeyboardInterrupt``; both reach ``on_exception``. Other exceptions (a diverged
    loss, a bug) save nothing, so ``last.ckpt`` never holds a broken state; neither does an
    interrupted test (the weights under test may be the best, not the last, checkpoint's).

    Attributes
    ----------
    signal : signal.Signals or None
        The signal that stopped the run.
    path : Path or None
        The checkpoint written.
    """

    def __init__(self, dirpath: str | Path):
        self.dirpath = Path(dirpath)
        self.signal: signal.Signals | None = None
        self.path: Path | None = None

    def on_exception(self, trainer, pl_module, exception: BaseException) -> None:
        from pytorch_lightning.utilities.exceptions import SIGTERMException

        if isinstance(exception, SIGTERMException):
            self.signal = signal.SIGTERM
        elif isinstance(exception, KeyboardInterrupt):
            self.signal = signal.SIGINT
        else:
            return
        if trainer.state.fn != "fit":  # testing: last.ckpt already holds the final weights
            self.path = self.dirpath / "last.ckpt"
            return
        self.path = self.dirpath / "last.ckpt"
        trainer.save_checkpoint(self.path)


def check_train_config(cfg: DictConfig) -> None:
    """Refuse config values that cannot train, before any work (module docstring)."""
    check_int(cfg.model.get("k"), "model.k", fix="the number of eigenvalues, e.g. model.k=30.")
    if "batch_size" in cfg.data:
        check_int(cfg.data.batch_size, "data.batch_size", fix="e.g. data.batch_size=16.")
    if cfg.get("test_ckpt", "last") not in ("last", "best"):
        raise ConfigError(f"test_ckpt must be 'last' or 'best', got {cfg.test_ckpt!r}.")
    trainer = cfg.trainer
    max_steps = trainer.get("max_steps", -1)
    if max_steps not in (None, -1):
        check_int(max_steps, "trainer.max_steps", fix="or leave it at -1 (no step limit).")
    if trainer.get("max_epochs", 1) is None:
        if max_steps in (None, -1):
            raise ConfigError(
                "trainer.max_epochs=null with no trainer.max_steps would train forever; set "
                "trainer.max_epochs=<n> (>= 1) or trainer.max_steps=<n>."
            )
    else:
        check_int(
            trainer.max_epochs,
            "trainer.max_epochs",
            fix="Lightning's -1 (train forever) is refused; give the number of epochs, e.g. "
            "trainer.max_epochs=100.",
        )
    check_run_options(cfg)  # seed, num_threads
    optimizer = cfg.model.get("optimizer")
    if isinstance(optimizer, DictConfig) and optimizer.get("lr") is not None:
        check_float(
            optimizer.lr, "model.optimizer.lr", minimum=0, exclusive_minimum=True,
            fix="the learning rate, e.g. model.optimizer.lr=1e-4.",
        )  # fmt: skip
    for key in ("train", "test"):
        if cfg.get(key) is not None:
            check_bool(cfg[key], key)
    for key in ("model", "data", "trainer"):
        check_bool_options(cfg.get(key), key)
    check_accelerator(trainer)


def check_resume(cfg: DictConfig, ckpt: dict, ckpt_path) -> None:
    """Refuse resuming a checkpoint that this config cannot continue, before any work: another
    ``k`` or sub-network, or a ``trainer.max_epochs`` below the epochs it already trained."""
    hp = ckpt.get("hyper_parameters") or {}
    fix = (
        "resume with the run's own overrides (its .hydra/overrides.yaml), or drop ckpt_path= "
        "to start a new run"
    )
    if "k" in hp and int(hp["k"]) != int(cfg.model.k):
        raise ConfigError(
            f"ckpt_path={ckpt_path} was trained with model.k={hp['k']}, but this run has "
            f"model.k={cfg.model.k}; pass model.k={hp['k']} to resume it, or drop ckpt_path= "
            "to start a new run."
        )
    for part in ("encoder", "decoder", "pi", "rho"):
        stored = hp.get(part)
        wanted = cfg.model.get(part)
        if isinstance(stored, dict) and isinstance(wanted, DictConfig):
            a, b = stored.get("_target_"), wanted.get("_target_")
            if a and b and a != b:
                raise ConfigError(
                    f"ckpt_path={ckpt_path} holds another model: its {part} is {a}, this run's "
                    f"model.{part} is {b}; {fix}."
                )
    max_epochs = cfg.trainer.get("max_epochs")
    progress = (ckpt.get("loops") or {}).get("fit_loop", {}).get("epoch_progress", {})
    done = int(progress.get("current", {}).get("processed", ckpt.get("epoch", 0)))
    if max_epochs is not None and int(max_epochs) < done:
        raise ConfigError(
            f"ckpt_path={ckpt_path} has already trained {done} epochs, more than "
            f"trainer.max_epochs={max_epochs}, so resuming would train nothing; pass "
            f"trainer.max_epochs=<more than {done}> to continue it."
        )


def check_resume_model(model: torch.nn.Module, ckpt: dict, ckpt_path) -> None:
    """Refuse a checkpoint whose weights do not fit ``model`` (other sizes), naming the first
    tensor that differs, before fitting starts."""
    state = ckpt.get("state_dict") or {}
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    extra = sorted(set(state) - set(own))
    if missing or extra:
        name = (missing or extra)[0]
        where = "this run's model has" if missing else "the checkpoint has"
        raise ConfigError(
            f"ckpt_path={ckpt_path} holds another model: {where} a tensor {name!r} the other "
            "lacks; resume with the run's own overrides (its .hydra/overrides.yaml), or drop "
            "ckpt_path= to start a new run."
        )
    for name, tensor in own.items():
        if tuple(state[name].shape) != tuple(tensor.shape):
            raise ConfigError(
                f"ckpt_path={ckpt_path} holds another model: {name} has shape "
                f"{tuple(state[name].shape)} there and {tuple(tensor.shape)} in this run's "
                "model; resume with the run's own overrides (its .hydra/overrides.yaml), or "
                "drop ckpt_path= to start a new run."
            )


@contextlib.contextmanager
def _exit_on_interrupt(trainer: pl.Trainer, interrupt: InterruptCheckpoint):
    """SIGTERM / SIGINT (saved by ``interrupt``): log the resume command, exit 128 + signal."""
    try:
        yield
    except (SystemExit, KeyboardInterrupt):
        if interrupt.signal is None:
            raise
        log.error(
            "%s: stopped at epoch %d, global step %d; saved %s\nresume with: %s",
            interrupt.signal.name,
            trainer.current_epoch,
            trainer.global_step,
            interrupt.path,
            _resume_command(interrupt.path),
        )
        raise SystemExit(128 + int(interrupt.signal)) from None


def _resume_command(ckpt: Path) -> str:
    """The command line that resumes this run from ``ckpt``."""
    overrides = []
    try:
        from hydra.core.hydra_config import HydraConfig

        overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith("ckpt_path=")]
    except (ValueError, ImportError):  # not running under @hydra.main (tests, notebooks)
        pass
    return shlex.join([sys.executable, "src/train.py", *overrides, f"ckpt_path={ckpt}"])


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
        raise InputError(
            f"data ({cfg.data.get('path')}): the datamodule has no fixed number of "
            f"{'points' if mode == 'points' else 'vertices'} per shape; set data.n_points "
            "(point-cloud mode) or use a dataset whose shapes share connectivity (mesh mode)."
        )
    with open_dict(cfg):
        for key, value in sizes.items():
            if OmegaConf.is_missing(cfg.model, key):
                cfg.model[key] = int(value)
            elif cfg.model[key] != value:
                raise InputError(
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
            raise ConfigError(
                f"model.latent_dim=null needs a decoder whose latent is given by the data "
                f"(model=ict_basis, model=smal_params); {cfg.model.decoder._target_} is not."
            )
        with open_dict(cfg):
            cfg.model.latent_dim = int(decoder.latent_dim_from_data(datamodule.path))
    if int(cfg.model.k) != int(datamodule.k):
        raise InputError(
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
    check_train_config(cfg)
    ckpt_path = cfg.get("ckpt_path") if cfg.get("train", True) else None
    if ckpt_path:
        # Fail before any work, naming the file and the fix (missing, truncated, foreign).
        resumed = read_checkpoint(ckpt_path)
        check_resume(cfg, resumed, ckpt_path)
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
    if ckpt_path:
        check_resume_model(model, resumed, ckpt_path)
        del resumed
    callbacks = instantiate_collection(cfg.get("callbacks"), "callbacks")
    ckpt_dir = Path(cfg.paths.output_dir) / "checkpoints"
    interrupt = InterruptCheckpoint(ckpt_dir)
    callbacks.append(interrupt)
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
        with _exit_on_interrupt(trainer, interrupt):
            trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt_path)
        last = ckpt_dir / "last.ckpt"
        if last.is_file():
            log.info("last checkpoint: %s", last)
            log.info("resume (e.g. with a larger trainer.max_epochs): %s", _resume_command(last))
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    if cfg.get("test", False):
        # The monitored checkpoint callback holds the best model (the "last" one has none).
        best = next((cb.best_model_path for cb in trainer.checkpoint_callbacks if cb.monitor), "")
        if best:
            log.info("Best-validation checkpoint: %s", best)
        which = cfg.get("test_ckpt", "last")
        if which == "best" and not best:
            log.warning("no best checkpoint: testing the current weights")
        # "last": the weights after the final epoch (fixed-epoch evaluation, the protocol of
        # the paper's tables); "best": the best-validation checkpoint.
        ckpt = best if which == "best" and best else None
        log.info("Testing %s", ckpt or f"the weights after epoch {trainer.current_epoch}")
        with _exit_on_interrupt(trainer, interrupt):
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
