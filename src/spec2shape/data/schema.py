"""Constants and provenance helpers of the dataset file format (``docs/dataset_format.md``)."""

from __future__ import annotations

import os
from importlib import metadata

FORMAT_NAME = "spec2shape-dataset"
FORMAT_VERSION = 1
SPLIT_NAMES = ("train", "val", "test")


def spec2shape_version() -> str:
    """Installed spec2shape version (``"unknown"`` when run from an uninstalled tree)."""
    try:
        return metadata.version("spec2shape")
    except metadata.PackageNotFoundError:
        return "unknown"


def default_prepare_hint(path: str | os.PathLike) -> str:
    """Generic instructions printed when a dataset file does not exist."""
    return (
        f"create it with the matching preparation script, e.g. `python data_prep/<dataset>.py "
        f"--out {path}` (see docs/datasets.md), then `python data_prep/compute_spectra.py {path}`"
    )
