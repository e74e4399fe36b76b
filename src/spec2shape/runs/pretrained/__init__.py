"""Small pretrained models shipped with the package: a first look without training.

``spec2shape.runs.open_run(pretrained=name)`` opens one as a :class:`~spec2shape.runs.run.Run`,
exactly as ``open_run(ckpt_path=…)`` opens a checkpoint, so everything that works over a
trained run (``src/explore.py``, ``src/apply.py``, ``decode_spectrum``) works over a shipped
one::

    from spec2shape.apps.shape_from_spectrum import decode_spectrum
    from spec2shape.runs import open_run
    from spec2shape.runs.inputs import read_eigenvalues

    run = open_run(pretrained="ict_face")
    face = decode_spectrum(run.model, read_eigenvalues("examples/ict_face_test0.evals.txt", 30))

This module reads a shipped folder (:func:`read_pretrained`); the run around it is
``open_run``'s.

Each model is a folder ``<name>/`` beside this module (package data, so it travels with
``pip install`` as with ``pip install -e .``):

* ``model.pt`` — the weights only (no optimiser state), parameters in **float16** (buffers —
  batch-norm statistics, the shape normalisation, the length scale — stay float32), with the
  model's hyper-parameters; read with ``torch.load(weights_only=True)`` and cast back to
  float32. The error change is measured when the folder is written and stored in
  ``metrics.json`` (``precision``).
* ``config.yaml`` — the resolved training config of the run (as ``src/train.py`` saved it).
* ``metrics.json`` — how it was trained (command, epochs, wall time, machine), the test
  error with the nearest-neighbour baseline beside it (the training run's summary, on the
  full test split), the float16 vs float32 errors, and the per-shape errors of the examples.
* ``examples.h5`` — a small dataset file in the project's format (``docs/dataset_format.md``)
  holding the template faces, a few test shapes with their spectra (split ``test``) and a few
  training shapes, among them those with the smallest and largest λ1 (split ``train``: the
  explorer's training-range warning and the apps' nearest-neighbour answer come from these;
  the NN baseline of ``metrics.json`` is over the full training split). The run's data
  config points at this file, so ``test:<i>`` inputs and the explorer's shapes need no
  dataset download.
* ``reference.npz`` — D(π(λ)) of the example test shapes by the float32 checkpoint before
  the cast (``decoded_float32``), what ``tests/test_pretrained.py`` compares against.

The folders are written by :func:`spec2shape.runs.export.export_pretrained`
(``python -m spec2shape.runs.export``) from a training run.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf

from spec2shape.errors import InputError, MissingFileError
from spec2shape.runs.checkpoints import build_model

__all__ = ["DEFAULT", "PRETRAINED", "Shipped", "pretrained_dir", "read_pretrained"]

#: name -> what it is (the folder ``<name>/`` beside this module)
PRETRAINED = {
    "ict_face": "ICT-FaceKit faces (1,022-vertex narrow-face template), mesh MLP, k = 30",
    "synthetic": "the procedural synthetic tubes (src/train.py's default), mesh MLP, k = 30",
}
#: what ``src/explore.py`` opens without a checkpoint
DEFAULT = "ict_face"
FORMAT = "spec2shape-pretrained"
WEIGHTS, CONFIG, METRICS, EXAMPLES, REFERENCE = (
    "model.pt",
    "config.yaml",
    "metrics.json",
    "examples.h5",
    "reference.npz",
)


def pretrained_dir(name: str) -> Path:
    """The folder of the shipped model ``name`` (one of :data:`PRETRAINED`)."""
    if name not in PRETRAINED:
        raise InputError(
            f"pretrained={name!r} is not a shipped model; choose one of {sorted(PRETRAINED)}."
        )
    path = Path(__file__).resolve().parent / name
    if not (path / WEIGHTS).is_file():
        raise MissingFileError(
            f"{path / WEIGHTS} is missing: the package was installed without its pretrained "
            "models; reinstall from a clone of the repository (pip install -e .)."
        )
    return path


@dataclass(frozen=True)
class Shipped:
    """A shipped model's folder, read: the model (float32, eval mode), its files' contents.

    Attributes
    ----------
    model : SpectralAutoencoder
    path : Path
        Its ``model.pt``.
    config : DictConfig
        ``config.yaml``, the resolved training config; its data path is replaced by
        ``examples.h5`` when the run is opened.
    metrics : dict
        ``metrics.json`` (training, test errors with the NN baseline, precision).
    """

    model: Any
    path: Path
    config: Any = field(repr=False)
    metrics: dict[str, Any] = field(default_factory=dict, repr=False)


def read_pretrained(name: str = DEFAULT) -> Shipped:
    """The shipped model ``name`` (float16 weights cast back to float32, eval mode, CPU).

    Raises
    ------
    InputError
        ``name`` is not one of :data:`PRETRAINED`, or its ``model.pt`` is not a shipped model.
    MissingFileError
        The package was installed without its model files.
    """
    directory = pretrained_dir(name)
    path = directory / WEIGHTS
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # a truncated / foreign file raises anything
        raise InputError(f"{path} is not a readable pretrained model ({err}).") from err
    if not isinstance(saved, dict) or saved.get("format") != FORMAT:
        raise InputError(f"{path}: not a {FORMAT} file (written by export_pretrained).")
    state = {
        key: value.float() if value.is_floating_point() else value
        for key, value in saved["state_dict"].items()
    }
    config = OmegaConf.load(directory / CONFIG)
    model = build_model(saved["hyper_parameters"], state, config.model.get("_target_"), path)
    metrics = json.loads((directory / METRICS).read_text())
    return Shipped(model=model, path=path, config=config, metrics=metrics)
