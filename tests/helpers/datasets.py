"""A tiny dataset file (spheres of random radius, analytic spectra) and the composed train
config for CPU runs on it."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import trimesh
from hydra import compose, initialize_config_dir

from helpers.spectra import sphere_eigenvalues
from spec2shape.data.store import write_dataset

ROOT = Path(__file__).resolve().parents[2]  # the repository
CONF = str(ROOT / "conf")
K_STORED = 10


def write_tiny_dataset(path: Path, n_shapes: int = 24, scale: float = 1.0) -> Path:
    """Spheres of random radius (icosphere, 42 vertices) with their analytic spectra.

    Splits 16/4/4 train/val/test, plus a stored 20-point vertex subset for point-cloud mode.
    """
    sphere = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(0)
    radius = rng.uniform(0.7, 1.3, n_shapes)
    vertices = scale * radius[:, None, None] * np.asarray(sphere.vertices)[None]
    index = np.sort(rng.choice(len(sphere.vertices), 20, replace=False))
    split = ["train"] * 16 + ["val"] * 4 + ["test"] * (n_shapes - 20)
    return write_dataset(
        path, vertices=vertices.astype(np.float32), faces=np.asarray(sphere.faces), K=K_STORED,
        split=split, points=vertices[:, index].astype(np.float32), point_index=index,
        evals=sphere_eigenvalues(K_STORED, radius) / scale**2,
        attrs={"source": "test", "generator": "icosphere"},
    )  # fmt: skip


def compose_train(*overrides: str, hydra_cfg: bool = False):
    """Compose conf/train.yaml with ``overrides`` (the Hydra config too with ``hydra_cfg``)."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=hydra_cfg)


def tiny_cfg(data_path: Path, out: Path, *overrides: str):
    """Compose conf/train.yaml for CPU runs on the tiny file, writing under ``out``."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                f"data.path={data_path}",
                f"paths.output_dir={out}",
                "data.batch_size=8",
                "model.k=4",
                "trainer.accelerator=cpu",
                "trainer.enable_progress_bar=false",
                "trainer.enable_model_summary=false",
                "trainer.log_every_n_steps=1",
                "logger=many_loggers",
                *overrides,
            ],
        )
    return cfg


def read_csv_metrics(out: Path) -> list[dict[str, str]]:
    with open(out / "csv" / "metrics.csv") as f:
        return list(csv.DictReader(f))


def train_cfg(out: Path, *overrides: str):
    """Compose conf/train.yaml for short CPU runs writing under ``out`` (data from overrides)."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(
            "train",
            overrides=[
                f"paths.output_dir={out}", "model.k=4", "data.batch_size=4",
                "trainer.accelerator=cpu", "trainer.enable_progress_bar=false",
                "trainer.enable_model_summary=false", "trainer.log_every_n_steps=1",
                "logger=csv", *overrides,
            ],
        )  # fmt: skip
