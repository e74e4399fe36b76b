"""Fixtures shared by the test modules; the code behind them is in ``tests/helpers/``.

Markers: ``slow`` (registered in pyproject.toml) marks the heavy integration tests (DDP,
Chromium, Dask, the config matrix, long trainings); ``pytest -m "not slow"`` is the quick
developer loop, plain ``pytest`` runs everything.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers.datasets import write_tiny_dataset
from helpers.runs import write_sphere_run


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The tiny sphere dataset (:func:`helpers.datasets.write_tiny_dataset`), per module."""
    return write_tiny_dataset(tmp_path_factory.mktemp("data") / "tiny.h5")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """``(root, data, model)``: a run directory as src/train.py leaves it (checkpoint,
    .hydra/config.yaml, its sphere dataset; :func:`helpers.runs.write_sphere_run`)."""
    return write_sphere_run(tmp_path_factory.mktemp("run"))
