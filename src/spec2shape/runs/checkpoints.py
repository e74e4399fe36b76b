"""Checkpoint files: read one with errors that name it, and build its model.

:func:`read_checkpoint` loads a Lightning checkpoint onto the CPU; :func:`build_model` builds
the model class from saved hyper-parameters and weights (shared by checkpoints and the shipped
models). Opening a whole trained run — model, run directory, config, data — is
:func:`spec2shape.runs.run.open_run`'s job; training's resume checks its ``ckpt_path`` here
first.

Bad input fails early with the path and the fix: a missing file, a file that is not a
Lightning checkpoint (wrong format, truncated download or copy), or a checkpoint whose
hyper-parameters do not build the model class.
"""

from __future__ import annotations

import logging
import os
import zipfile
from pathlib import Path
from typing import Any

import hydra.utils
import torch

from spec2shape.errors import InputError, MissingFileError
from spec2shape.models.spectral_ae import SpectralAutoencoder

log = logging.getLogger(__name__)

__all__ = ["build_model", "read_checkpoint"]

_FIX = "pass ckpt_path=<run dir>/checkpoints/<name>.ckpt written by src/train.py"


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
        raise MissingFileError(f"ckpt_path={str(path)!r} {kind}; {_FIX}.")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as err:
        size = path.stat().st_size
        raise InputError(
            f"{path} ({size} bytes) is not a readable PyTorch checkpoint ({type(err).__name__}: "
            f"{str(err).splitlines()[0] if str(err) else 'no detail'}); the file is truncated "
            f"or of another format: copy it again or {_FIX}."
        ) from err
    except Exception as err:  # unpickling arbitrary bytes raises anything
        raise InputError(
            f"{path} is not a PyTorch checkpoint ({type(err).__name__}: {err}); {_FIX}."
        ) from err
    missing = [key for key in ("state_dict", "hyper_parameters") if key not in ckpt]
    if not isinstance(ckpt, dict) or missing:
        raise InputError(
            f"{path} is a torch file but not a Lightning checkpoint of spec2shape (missing "
            f"{missing or 'everything: not a dict'}); {_FIX}."
        )
    return ckpt


def build_model(hparams, state_dict, target: str | None, source: str | os.PathLike):
    """The model class ``target`` (an import path; default :class:`SpectralAutoencoder`) built
    from its saved hyper-parameters with ``state_dict`` loaded, in eval mode; ``source`` names
    the file in errors (a checkpoint, a shipped pretrained model)."""
    cls = hydra.utils.get_class(target) if target else SpectralAutoencoder
    try:
        model = cls(**hparams)
        model.load_state_dict(state_dict)
    except (TypeError, RuntimeError, ValueError) as err:
        raise InputError(
            f"{source}: its hyper-parameters / weights do not build {cls.__name__} ({err}); "
            f"was it written by another version or model? {_FIX}."
        ) from err
    model.eval()
    log.info("loaded %s (k=%d) from %s", cls.__name__, int(model.hparams.k), source)
    return model
