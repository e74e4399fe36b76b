"""Trained runs from their checkpoints: the model (eval mode) and, on demand, its data.

Everything that works over a trained model — ``src/eval.py``, the applications, the
explorer, the isospectralization hybrid — starts from :func:`load_trained`. A run directory
written by ``src/train.py`` looks like ``<run>/checkpoints/<name>.ckpt`` next to
``<run>/.hydra/config.yaml``; the model is rebuilt from the checkpoint alone (its
hyper-parameters hold the full network configs) and the training data config is read from
the run's saved Hydra config, so :meth:`TrainedRun.datamodule` opens exactly the dataset the
model was trained on (``${paths.data_dir}`` resolves against ``SPEC2SHAPE_DATA_DIR`` and the
repository as in training).

Bad input fails early with the path and the fix: a missing file, a file that is not a
Lightning checkpoint (wrong format, truncated download or copy), or a checkpoint whose
hyper-parameters do not build the model class.
"""

from __future__ import annotations

import logging
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import hydra.utils
import torch
from omegaconf import DictConfig, OmegaConf

from spec2shape.errors import ConfigError

log = logging.getLogger(__name__)

__all__ = ["TrainedRun", "build_model", "find_run_config", "load_trained", "read_checkpoint"]

DEFAULT_MODEL = "spec2shape.models.spectral_ae.SpectralAutoencoder"
_FIX = "pass ckpt_path=<run dir>/checkpoints/<name>.ckpt written by src/train.py"


def find_run_config(ckpt_path: str | os.PathLike) -> Path | None:
    """The training run's ``.hydra/config.yaml`` for a checkpoint, or None.

    Looked up in the checkpoint's directory and up to two levels above it (Lightning writes
    ``<run>/checkpoints/*.ckpt``).
    """
    ckpt_path = Path(ckpt_path).resolve()
    for d in list(ckpt_path.parents)[:3]:
        candidate = d / ".hydra" / "config.yaml"
        if candidate.is_file():
            return candidate
    return None


def read_checkpoint(ckpt_path: str | os.PathLike) -> dict[str, Any]:
    """Load a Lightning checkpoint onto the CPU, with errors that name the file.

    Raises
    ------
    FileNotFoundError
        If ``ckpt_path`` does not exist or is a directory.
    ValueError
        If it is not a readable checkpoint (not a torch file, truncated, or without the
        ``state_dict`` / ``hyper_parameters`` that Lightning writes).
    """
    path = Path(ckpt_path)
    if not path.is_file():
        kind = "is a directory" if path.is_dir() else "does not exist"
        raise FileNotFoundError(f"ckpt_path={str(path)!r} {kind}; {_FIX}.")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as err:
        size = path.stat().st_size
        raise ValueError(
            f"{path} ({size} bytes) is not a readable PyTorch checkpoint ({type(err).__name__}: "
            f"{str(err).splitlines()[0] if str(err) else 'no detail'}); the file is truncated "
            f"or of another format: copy it again or {_FIX}."
        ) from err
    except Exception as err:  # unpickling arbitrary bytes raises anything
        raise ValueError(
            f"{path} is not a PyTorch checkpoint ({type(err).__name__}: {err}); {_FIX}."
        ) from err
    missing = [key for key in ("state_dict", "hyper_parameters") if key not in ckpt]
    if not isinstance(ckpt, dict) or missing:
        raise ValueError(
            f"{path} is a torch file but not a Lightning checkpoint of spec2shape (missing "
            f"{missing or 'everything: not a dict'}); {_FIX}."
        )
    return ckpt


@dataclass
class TrainedRun:
    """A trained model with its checkpoint path and its run's saved config.

    Attributes
    ----------
    model : SpectralAutoencoder
        In eval mode on the CPU (batch norm uses running statistics, so single shapes work).
    ckpt_path : Path
    run_config : DictConfig or None
        The training run's ``.hydra/config.yaml`` (unresolved), None when the checkpoint was
        moved away from its run directory.
    """

    model: Any
    ckpt_path: Path
    run_config: DictConfig | None = field(default=None, repr=False)

    @property
    def k(self) -> int:
        """Number of eigenvalues λ1..λk the model maps."""
        return int(self.model.hparams.k)

    @property
    def mode(self) -> str:
        """``"points"`` for point-cloud models (Chamfer reconstruction), else ``"mesh"``."""
        return "points" if self.model.hparams.recon == "chamfer" else "mesh"

    def data_config(
        self,
        *,
        paths: Mapping[str, Any] | None = None,
        rebuild_missing: bool = False,
        **overrides: Any,
    ) -> DictConfig:
        """The training run's data config, restored: the one place that does it.

        The run's saved ``data`` section with ``overrides`` applied (``path=…``, or any
        ``data.<key>`` of a command line, dotted keys allowed), ``k`` set to the model's, and
        every interpolation resolved against the run's own saved values — ``${paths.…}``
        (with ``paths`` merged on top), ``${seed}``, ``${k}`` — so the data is found, split and
        subsampled as in training.

        Parameters
        ----------
        paths : mapping, optional
            ``paths`` keys that replace the run's (e.g. an evaluating job's
            ``paths.data_dir=…``: the datasets moved).
        rebuild_missing : bool
            Keep the data config's ``prepare`` (a missing synthetic file is rebuilt, an
            interrupted one resumed). Default False: a trained run's dataset exists, so a
            missing one is an error naming the file, never silently regenerated.
        **overrides
            Data keys and values applied on top of the saved config.

        Returns
        -------
        DictConfig
            Resolved, ready for ``hydra.utils.instantiate``.

        Raises
        ------
        ConfigError
            If the run's config was not found next to the checkpoint and no ``path`` is given.
        """
        if self.run_config is None or "data" not in self.run_config:
            if "path" not in overrides:
                raise ConfigError(
                    f"no .hydra/config.yaml found next to {self.ckpt_path}: the training "
                    "dataset is unknown; pass its path explicitly (data.path=<file>.h5)."
                )
            base = OmegaConf.create(
                {"data": {"_target_": "spec2shape.data.datamodules.SpectralDataModule"}}
            )
        else:
            keep = [key for key in ("data", "paths", "seed", "k") if key in self.run_config]
            base = OmegaConf.masked_copy(self.run_config, keep)
        cfg = OmegaConf.merge(base, {"model": {"k": self.k}})
        if paths:
            cfg.paths = OmegaConf.merge(cfg.get("paths") or {}, paths)
        for key, value in overrides.items():
            OmegaConf.update(cfg, f"data.{key}", value, merge=False)
        cfg.data.k = self.k
        if not rebuild_missing:
            cfg.data.pop("prepare", None)
        return OmegaConf.create(OmegaConf.to_container(cfg.data, resolve=True))

    def datamodule(self, stage: str | None = "test", **overrides: Any):
        """The training run's :class:`SpectralDataModule`, set up for ``stage``."""
        dm = hydra.utils.instantiate(self.data_config(**overrides))
        dm.prepare_data()
        dm.setup(stage)
        return dm


def load_trained(ckpt_path: str | os.PathLike, model_class: str | None = None) -> TrainedRun:
    """Load a trained run: model from the checkpoint, config from its run directory.

    Parameters
    ----------
    ckpt_path : path-like
        ``<run>/checkpoints/<name>.ckpt``.
    model_class : str, optional
        Import path of the LightningModule; default: the run config's ``model._target_``,
        else :data:`DEFAULT_MODEL`.
    """
    path = Path(ckpt_path)
    ckpt = read_checkpoint(path)
    cfg_path = find_run_config(path)
    run_cfg = OmegaConf.load(cfg_path) if cfg_path else None
    target = model_class or (run_cfg.get("model", {}).get("_target_") if run_cfg else None)
    model = build_model(ckpt["hyper_parameters"], ckpt["state_dict"], target, path)
    return TrainedRun(model=model, ckpt_path=path, run_config=run_cfg)


def build_model(hparams, state_dict, target: str | None, source: str | os.PathLike):
    """The model class ``target`` (default :data:`DEFAULT_MODEL`) built from its saved
    hyper-parameters with ``state_dict`` loaded, in eval mode; ``source`` names the file in
    errors (a checkpoint, a shipped pretrained model)."""
    cls = hydra.utils.get_class(target or DEFAULT_MODEL)
    try:
        model = cls(**hparams)
        model.load_state_dict(state_dict)
    except (TypeError, RuntimeError, ValueError) as err:
        raise ValueError(
            f"{source}: its hyper-parameters / weights do not build {cls.__name__} ({err}); "
            f"was it written by another version or model? {_FIX}."
        ) from err
    model.eval()
    log.info("loaded %s (k=%d) from %s", cls.__name__, int(model.hparams.k), source)
    return model
