"""Constants and provenance helpers of the dataset file format (``docs/dataset_format.md``)."""

from __future__ import annotations

import os
from importlib import metadata

from spec2shape.errors import InputError

FORMAT_NAME = "spec2shape-dataset"
FORMAT_VERSION = 1
SPLIT_NAMES = ("train", "val", "test")
# Length units a file may declare in its ``length_unit`` root attribute, in metres. Every
# source records one (metres for COMA and SMAL, centimetres for raw ICT-FaceKit, whatever a
# mesh folder declares, a documented choice for the synthetic sets); eigenvalues are then in
# 1/length_unit². Models convert to one objective unit with these factors.
LENGTH_UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001}


def length_unit_metres(unit: str, where: str = "length_unit") -> float:
    """Metres per ``unit`` (one of :data:`LENGTH_UNITS`); a clear error names ``where``."""
    if unit not in LENGTH_UNITS:
        raise InputError(
            f"{where}: unknown length unit {unit!r}; use one of {sorted(LENGTH_UNITS)} "
            "(metres per unit: " + ", ".join(f"{k}={v:g}" for k, v in LENGTH_UNITS.items()) + ")."
        )
    return LENGTH_UNITS[unit]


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
