"""The trained run as one object: ``open_run(...) -> Run``.

Everything that serves a trained model — ``src/eval.py``, ``src/apply.py``, ``src/explore.py``,
the export of a shipped model, the benchmarks — opens it here, the same way::

    run = open_run(ckpt_path="outputs/train/runs/<time>/checkpoints/last.ckpt")
    run = open_run(pretrained="ict_face")             # a model shipped with the package

A :class:`Run` holds

* the model (eval mode, CPU), rebuilt from the checkpoint alone (its hyper-parameters hold
  the full network configs) or from a shipped ``model.pt``;
* its :class:`~spec2shape.run_dir.RunDir` (the one rule from a checkpoint to its run) and the
  training config saved there, and the checkpoint's metadata (epoch, step);
* :attr:`Run.k`, the one home of the number of eigenvalues (the model's); the data config,
  the datamodule and the arrays all take it from here;
* the data: :meth:`Run.data` is the one view of the run's dataset — its resolved config,
  the datamodule built from that config (:meth:`RunData.datamodule`) and the arrays read from
  the same file — restored from the training config with the command line's overrides
  (:class:`RunOverrides`, the one collector of ``data.<key>=…`` / ``paths.<key>=…``);
* :attr:`Run.settings`, the dataset's recorded spectrum settings
  (:class:`~spec2shape.spectral.settings.SpectrumSettings`), and :meth:`Run.spectrum`, which
  computes a user mesh's λ1..λk with them — so a spectrum given to the model is computed as
  its training spectra were.

Errors name the file and the fix: a missing, truncated or foreign checkpoint
(:func:`~spec2shape.runs.checkpoints.read_checkpoint`), a missing dataset, a dataset of another
vertex count than the model's, both or neither of ``ckpt_path`` / ``pretrained``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from spec2shape.errors import ConfigError, InputError
from spec2shape.run_dir import RunDir
from spec2shape.runs.checkpoints import build_model, read_checkpoint
from spec2shape.runs.inputs import RunData
from spec2shape.runs.pretrained import EXAMPLES, PRETRAINED, read_pretrained
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

__all__ = ["Run", "RunOverrides", "open_run", "parse_overrides"]

_CKPT_FIX = "pass ckpt_path=<run dir>/checkpoints/<name>.ckpt written by src/train.py"


def parse_overrides(overrides: list[str]):
    """Command-line override strings as Hydra parses them (``key_or_group``, ``value()``…)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_overrides(overrides=list(overrides))


def _command_line() -> list[str] | None:
    """This Hydra job's command-line overrides; None outside a Hydra app."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    return list(HydraConfig.get().overrides.task)


@dataclass(frozen=True)
class RunOverrides:
    """What a command line changes about a trained run's data: the one collector.

    Attributes
    ----------
    data : dict
        ``data.<key>`` → value, applied on top of the run's saved data config (dotted keys
        allowed: ``data.prepare.options.workers``).
    paths : dict
        ``paths.<key>`` → value, replacing the run's (a moved data directory).
    data_group : bool
        ``data=<name>`` was given: the job asks for a data config of its own (eval's policy).
    model : tuple of str
        The ``model.<key>`` overrides, as typed (eval refuses them: the model is the
        checkpoint's).
    """

    data: dict[str, Any] = field(default_factory=dict)
    paths: dict[str, Any] = field(default_factory=dict)
    data_group: bool = False
    model: tuple[str, ...] = ()

    @classmethod
    def collect(cls, cfg: DictConfig, overrides: list[str] | None = None) -> RunOverrides:
        """The overrides of a composed ``cfg``.

        In a Hydra job (or with ``overrides``, the list ``cfg`` was composed with) they are
        the command line's ``data.<key>=…`` and ``paths.<key>=…``, with the values as
        composed into ``cfg`` (interpolations resolved). Without a command line (``cfg``
        built in Python) they are the non-null keys of a ``data`` section that is not a data
        config of its own (no ``_target_``: ``conf/apply.yaml``'s and ``conf/explore.yaml``'s
        ``data.path: null`` means "the run's").
        """
        overrides = _command_line() if overrides is None else list(overrides)
        if overrides is None:
            section = cfg.get("data")
            if section is None or "_target_" in section:
                return cls()
            values = OmegaConf.to_container(section, resolve=True)
            return cls(data={key: value for key, value in values.items() if value is not None})
        data: dict[str, Any] = {}
        paths: dict[str, Any] = {}
        model: list[str] = []
        group = False
        for o in parse_overrides(overrides):
            key = o.key_or_group
            if key == "data" and o.package is None:
                group = True
            elif o.is_delete():
                continue
            elif key.startswith("model."):
                model.append(o.input_line or key)
            for section, into in (("data", data), ("paths", paths)):
                if key.startswith(section + "."):
                    value = OmegaConf.select(cfg, key)
                    if OmegaConf.is_config(value):
                        value = OmegaConf.to_container(value, resolve=True)
                    into[key[len(section) + 1 :]] = value
        # conf/apply.yaml's and conf/explore.yaml's data.path: null means "the run's".
        data = {key: value for key, value in data.items() if value is not None}
        return cls(data=data, paths=paths, data_group=group, model=tuple(model))


@dataclass
class Run:
    """A trained model with what serves it (module docstring).

    Attributes
    ----------
    model : SpectralAutoencoder
        Eval mode, CPU (batch norm uses its running statistics, so single shapes work).
    ckpt_path : Path
        The checkpoint, or a shipped model's ``model.pt``.
    config : DictConfig or None
        The training run's saved config (unresolved); None for a checkpoint moved away from
        its run directory.
    run_dir : RunDir or None
        The training run's directory (None: moved checkpoint, shipped model).
    name : str or None
        The shipped model's name (``open_run(pretrained=…)``), else None.
    metrics : dict
        A shipped model's ``metrics.json`` (empty for a checkpoint).
    epoch, global_step : int or None
        The checkpoint's training state (None for a shipped model).
    overrides : RunOverrides
        Applied to the run's data config.
    """

    model: Any
    ckpt_path: Path
    config: DictConfig | None = field(default=None, repr=False)
    run_dir: RunDir | None = None
    name: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict, repr=False)
    epoch: int | None = None
    global_step: int | None = None
    overrides: RunOverrides = field(default_factory=RunOverrides)
    data_section: DictConfig | None = field(default=None, repr=False)

    # -- the model ---------------------------------------------------------------------------
    @property
    def k(self) -> int:
        """Number of eigenvalues λ1..λk the model maps: the one home of k."""
        return int(self.model.hparams.k)

    @property
    def mode(self) -> str:
        """``"points"`` for point-cloud models (Chamfer reconstruction), else ``"mesh"``."""
        return "points" if self.model.hparams.recon == "chamfer" else "mesh"

    @property
    def label(self) -> str:
        """How logs name it: the checkpoint path, or ``the shipped model 'ict_face'``."""
        return f"the shipped model {self.name!r}" if self.name else str(self.ckpt_path)

    # -- the data ----------------------------------------------------------------------------
    def data_config(self, *, rebuild_missing: bool = False) -> DictConfig:
        """The training run's data config, restored: the one place that does it.

        The run's saved ``data`` section (or the data config the job chose,
        ``open_run(data_section=…)``) with :attr:`overrides` applied, ``k`` = :attr:`k`, and
        every interpolation — ``${paths.…}`` (the overrides' ``paths`` on top), ``${seed}``
        — resolved against the run's own saved values, so the data is found, split and
        subsampled as in training. A shipped model's data is its ``examples.h5``.

        Parameters
        ----------
        rebuild_missing : bool
            Keep the data config's ``prepare`` (a missing synthetic file is rebuilt, an
            interrupted one resumed: eval of a run on the default). Default False: a trained
            run's dataset exists, so a missing one is an error naming the file.

        Raises
        ------
        ConfigError
            No run config next to the checkpoint and no ``data.path`` given; a ``data.k``
            override that is not the model's k.
        """
        given_k = self.overrides.data.get("k")
        if given_k is not None and int(given_k) != self.k:
            raise ConfigError(
                f"data.k={given_k} but {self.label} maps k={self.k} eigenvalues; drop the "
                "data.k override (k is the model's)."
            )
        data = dict(self.overrides.data)
        if self.name:
            data.setdefault("path", str(self.ckpt_path.parent / EXAMPLES))
        if self.data_section is not None:
            keep = [key for key in ("paths", "seed") if self.config and key in self.config]
            base = OmegaConf.masked_copy(self.config, keep) if keep else OmegaConf.create({})
            base.data = OmegaConf.create(OmegaConf.to_container(self.data_section))
        elif self.config is None or "data" not in self.config:
            if "path" not in data:
                raise ConfigError(
                    f"no .hydra/config.yaml found next to {self.ckpt_path}: the training "
                    "dataset is unknown; pass its path explicitly (data.path=<file>.h5)."
                )
            base = OmegaConf.create(
                {"data": {"_target_": "spec2shape.data.datamodules.SpectralDataModule"}}
            )
        else:
            keep = [key for key in ("data", "paths", "seed", "k") if key in self.config]
            base = OmegaConf.masked_copy(self.config, keep)
        cfg = OmegaConf.merge(base, {"model": {"k": self.k}})
        if self.overrides.paths:
            cfg.paths = OmegaConf.merge(cfg.get("paths") or {}, self.overrides.paths)
        for key, value in data.items():
            OmegaConf.update(cfg, f"data.{key}", value, merge=False)
        cfg.data.k = self.k
        if not rebuild_missing:
            cfg.data.pop("prepare", None)
        return OmegaConf.create(OmegaConf.to_container(cfg.data, resolve=True))

    @cached_property
    def _data(self) -> RunData:
        config = self.data_config()
        return RunData.open(config.path, self.k, config=config)

    def data(self) -> RunData:
        """The run's dataset in memory (shapes, spectra, splits, factors; read once, cached),
        opened from :meth:`data_config`, whose datamodule :meth:`RunData.datamodule` builds.

        Needs a dataset of shapes in correspondence (the applications' data); evaluation
        and the explorer only need :meth:`datamodule`, which reads no arrays up front.
        """
        return self._data

    def datamodule(self, stage: str | None = "test", *, rebuild_missing: bool = False):
        """The run's :class:`SpectralDataModule` of :meth:`data_config`, set up for ``stage``
        and checked against the model (:meth:`check_data`)."""
        import hydra.utils

        dm = hydra.utils.instantiate(self.data_config(rebuild_missing=rebuild_missing))
        dm.prepare_data()
        dm.setup(stage)
        self.check_data(dm)
        return dm

    def check_data(self, dm) -> None:
        """Refuse data whose shape size differs from the model's (another dataset).

        Raises
        ------
        InputError
            Another vertex count or dimension than the model was trained on.
        """
        hp = self.model.hparams
        sizes = {"dim": getattr(dm, "dim", None)}
        if self.mode == "mesh":
            sizes["n_vertices"] = dm.n_vertices
        for key, found in sizes.items():
            expected = hp.get(key)
            if expected is not None and found is not None and int(found) != int(expected):
                raise InputError(
                    f"{dm.path}: shapes with {key}={found}, but {self.label} was trained on "
                    f"{key}={expected}: the dataset is not the one this model was trained on; "
                    "pass the training run's dataset (or leave data.path at the run's)."
                )

    # -- spectra -----------------------------------------------------------------------------
    @cached_property
    def _file_attrs(self) -> tuple[str, dict, dict]:
        from spec2shape.data.store import open_dataset

        path = str(self.data_config().path)
        with open_dataset(path) as ds:
            return path, dict(ds.attrs), dict(ds.evals_attrs)

    @property
    def settings(self) -> SpectrumSettings:
        """The spectrum settings recorded in the run's dataset file (its ``evals``
        attributes, read by :meth:`SpectrumSettings.from_attrs` as :attr:`RunData.settings`)."""
        path, _, evals_attrs = self._file_attrs
        return SpectrumSettings.from_attrs(evals_attrs, source=path)

    @property
    def generator(self) -> str:
        """The dataset's ``generator`` attribute (what made it; the explorer adds notes)."""
        return str(self._file_attrs[1].get("generator", ""))

    def spectrum(self, vertices, faces, *, component: str = "error", source: str = "mesh"):
        """λ1..λk of a mesh computed with the dataset's own settings (:attr:`settings`)."""
        return self.settings.spectrum(vertices, faces, self.k, component=component, source=source)


def open_run(
    ckpt_path: str | os.PathLike | None = None,
    pretrained: str | None = None,
    *,
    overrides: RunOverrides | None = None,
    data_section: DictConfig | Mapping | None = None,
    model_class: str | None = None,
) -> Run:
    """Open a trained run from a checkpoint or a shipped model's name (exactly one).

    Parameters
    ----------
    ckpt_path : path-like, optional
        ``<run>/checkpoints/<name>.ckpt`` written by ``src/train.py`` (a moved checkpoint
        works too; its data then needs ``data.path``).
    pretrained : str, optional
        A shipped model (:data:`spec2shape.runs.pretrained.PRETRAINED`).
    overrides : RunOverrides, optional
        The command line's data / paths overrides (:meth:`RunOverrides.collect`).
    data_section : mapping, optional
        A data config that replaces the run's own (eval's ``data=<name>``).
    model_class : str, optional
        Import path of the LightningModule when the run's config does not name one (a moved
        checkpoint); default :class:`~spec2shape.models.spectral_ae.SpectralAutoencoder`.

    Raises
    ------
    ConfigError
        Both or neither of ``ckpt_path`` and ``pretrained``.
    MissingFileError, InputError
        From :func:`read_checkpoint` / :func:`read_pretrained`, naming the file and the fix.
    """
    ckpt = str(ckpt_path or "").strip()
    if ckpt and pretrained:
        raise ConfigError(
            f"ckpt_path={ckpt} and pretrained={pretrained} both name a model; pass one of "
            "them (drop pretrained= to use your checkpoint)."
        )
    if not ckpt and not pretrained:
        raise ConfigError(
            f"ckpt_path is required: {_CKPT_FIX}, or pretrained=<name> for a shipped model "
            f"({', '.join(sorted(PRETRAINED))})."
        )
    overrides = overrides or RunOverrides()
    section = None if data_section is None else OmegaConf.create(dict(data_section))
    if pretrained:
        shipped = read_pretrained(pretrained)
        return Run(
            model=shipped.model,
            ckpt_path=shipped.path,
            config=shipped.config,
            name=pretrained,
            metrics=shipped.metrics,
            overrides=overrides,
            data_section=section,
        )
    path = Path(ckpt)
    saved = read_checkpoint(path)
    run_dir = RunDir.of(path)
    config = OmegaConf.load(run_dir.config_path) if run_dir else None
    if run_dir:
        log.info("training config restored from %s", run_dir.config_path)
    target = (config.get("model", {}).get("_target_") if config else None) or model_class
    model = build_model(saved["hyper_parameters"], saved["state_dict"], target, path)
    return Run(
        model=model,
        ckpt_path=path,
        config=config,
        run_dir=run_dir,
        epoch=_int_or_none(saved.get("epoch")),
        global_step=_int_or_none(saved.get("global_step")),
        overrides=overrides,
        data_section=section,
    )


def _int_or_none(value) -> int | None:
    return None if value is None else int(np.asarray(value))
