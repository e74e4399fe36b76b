"""Write a shipped pretrained model folder from a training run (``spec2shape.runs.pretrained``).

    python -m spec2shape.runs.export <run>/checkpoints/last.ckpt ict_face \\
        --command "python src/train.py experiment=ict_mesh …" --machine "2-core VM"

Steps: open the run (``open_run``, the checkpoint read once), test it on its full test split
with Lightning's ``trainer.test`` as ``src/train.py`` does (``test/sfs_error``,
``test/spectrum_error``) and compute the NN baseline beside it (``nn_spectrum_test_error``);
cast the parameters to float16, load them as float32 into a copy and test again — the error
change is what ``metrics.json`` reports under ``precision``; then write ``model.pt``,
``config.yaml``, ``examples.h5`` (``n_test`` test shapes in file order, so ``test:<i>`` is the
i-th test shape of the dataset too, and ``n_train`` training shapes: those with the smallest
and largest λ1 and evenly spaced others), ``reference.npz`` and ``metrics.json``. The wall time
is read from the first and last timestamps of the run's Hydra log (``<run>/train.log``).
"""

from __future__ import annotations

import argparse
import copy
import datetime as dt
import json
import logging
import os
import re
from pathlib import Path

import numpy as np
import pytorch_lightning as pl
import torch
from omegaconf import OmegaConf

from spec2shape.data.store import open_dataset, write_dataset
from spec2shape.errors import InputError
from spec2shape.evaluation.summary import nn_spectrum_test_error
from spec2shape.geometry.io import save_mesh
from spec2shape.runs.inputs import write_eigenvalues
from spec2shape.runs.pretrained import CONFIG, EXAMPLES, FORMAT, METRICS, REFERENCE, WEIGHTS
from spec2shape.runs.run import open_run

log = logging.getLogger(__name__)

__all__ = ["export_pretrained", "shipped_state_dict", "write_example_inputs"]


def shipped_state_dict(model, dtype: torch.dtype = torch.float16) -> dict[str, torch.Tensor]:
    """The model's parameters in ``dtype``, its buffers unchanged (float32 / integer)."""
    params = {name for name, _ in model.named_parameters()}
    return {
        name: value.detach().to(dtype) if name in params else value.detach().clone()
        for name, value in model.state_dict().items()
    }


def _test(model, dm) -> dict[str, float]:
    trainer = pl.Trainer(
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    (metrics,) = trainer.test(model, datamodule=dm, verbose=False)
    return {key: float(value) for key, value in metrics.items()}


def _wall_time_s(run_dir: Path) -> float | None:
    logs = sorted(run_dir.glob("*.log"))
    text = logs[0].read_text() if logs else ""
    stamps = re.findall(r"^\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d),\d+\]", text, re.M)
    if len(stamps) < 2:
        return None
    first, last = (dt.datetime.strptime(s, "%Y-%m-%d %H:%M:%S") for s in (stamps[0], stamps[-1]))
    return (last - first).total_seconds()


def export_pretrained(
    ckpt_path: str | Path,
    out_dir: str | Path,
    *,
    command: str,
    machine: str,
    n_test: int = 8,
    n_train: int = 24,
) -> dict:
    """Write the pretrained folder ``out_dir`` from a run; returns its ``metrics.json``."""
    ckpt_path, out_dir = Path(ckpt_path), Path(out_dir)
    run = open_run(ckpt_path)
    if run.run_dir is None:
        raise InputError(
            f"{ckpt_path}: not inside a training run directory (no .hydra/config.yaml above "
            "it); export from <run>/checkpoints/<name>.ckpt written by src/train.py."
        )
    model = run.model
    dm = run.datamodule(None)
    full = _test(model, dm)
    nn = nn_spectrum_test_error(dm, model)

    state16 = shipped_state_dict(model)
    model16 = copy.deepcopy(model)
    model16.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in state16.items()}
    )
    model16.eval()
    half = _test(model16, dm)

    test_rows = dm.split_indices("test")[:n_test]
    train_rows = dm.split_indices("train")
    lam1 = dm.train_evals()[:, 0]
    picks = {int(np.argmin(lam1)), int(np.argmax(lam1))}
    picks |= {int(i) for i in np.linspace(0, len(train_rows) - 1, n_train - 2).round()}
    train_pick = np.sort(train_rows[sorted(picks)])[:n_train]
    rows = np.concatenate([test_rows, train_pick])
    with open_dataset(dm.path) as ds:
        vertices = np.asarray(ds.load_vertices(), dtype=np.float32)[rows]
        faces = np.asarray(ds.load_faces(), dtype=np.int64)
        evals = np.asarray(ds.evals_for(run.k), dtype=np.float64)[rows]
        attrs = {
            key: ds.attrs[key]
            for key in ("source", "generator", "seed", "length_unit")
            if key in ds.attrs
        }
        evals_meta = {k: v for k, v in ds.evals_attrs.items() if k not in ("K", "evals_done")}

    out_dir.mkdir(parents=True, exist_ok=True)
    attrs["subset_of"] = f"{dm.path.name}: rows {rows.tolist()} (test first, then train)"
    write_dataset(
        out_dir / EXAMPLES,
        vertices=vertices,
        faces=faces,
        K=run.k,
        split=["test"] * len(test_rows) + ["train"] * len(train_pick),
        evals=evals,
        evals_meta=evals_meta,
        attrs=attrs,
        overwrite=True,
    )
    lam = torch.as_tensor(evals[: len(test_rows)], dtype=torch.float32)
    truth = torch.as_tensor(vertices[: len(test_rows)])
    with torch.no_grad():
        dec32, dec16 = model.shape_from_spectrum(lam), model16.shape_from_spectrum(lam)
        err32 = model.reconstruction_error(dec32, truth).double().numpy()
        err16 = model16.reconstruction_error(dec16, truth).double().numpy()
    np.savez_compressed(out_dir / REFERENCE, decoded_float32=dec32.numpy())
    hparams = OmegaConf.to_container(OmegaConf.create(dict(model.hparams)), resolve=True)
    torch.save(
        {"format": FORMAT, "dtype": "float16", "hyper_parameters": hparams, "state_dict": state16},
        out_dir / WEIGHTS,
    )
    config = run.config.copy()
    for key in ("n_vertices", "dim"):  # ??? in the saved config: training fills them in
        config.model[key] = model.hparams[key]
    config.paths.output_dir = str(run.run_dir.root)  # was ${hydra:runtime.output_dir}
    config = OmegaConf.to_container(config, resolve=True)
    (out_dir / CONFIG).write_text(OmegaConf.to_yaml(config))

    unit = dm.length_unit
    squared = model.hparams.recon == "mse" or model.hparams.get("chamfer_squared", False)
    metric_unit = f"{unit}²" if squared else unit
    epochs = int(run.epoch) + 1
    metrics = {
        "trained": {
            "command": command,
            "dataset": f"{dm.path.name} ({dm.split_sizes})",
            "epochs": epochs,
            "wall_time_s": _wall_time_s(run.run_dir.root),
            "machine": machine,
            "checkpoint": ckpt_path.name,
        },
        "test": {
            "unit": metric_unit,
            "n_shapes": int(len(dm.split_indices("test"))),
            "sfs_error": full.get("test/sfs_error"),
            "nn_baseline_sfs_error": nn,
            "spectrum_error": full.get("test/spectrum_error"),
        },
        "precision": {
            "weights": "float16 parameters, float32 buffers",
            "sfs_error_float32": full.get("test/sfs_error"),
            "sfs_error_float16": half.get("test/sfs_error"),
            "spectrum_error_float32": full.get("test/spectrum_error"),
            "spectrum_error_float16": half.get("test/spectrum_error"),
            "max_vertex_change_examples": float((dec16 - dec32).abs().max()),
        },
        "examples": {
            "test_rows": test_rows.tolist(),
            "sfs_error_float32": err32.tolist(),
            "sfs_error_float16": err16.tolist(),
        },
    }
    (out_dir / METRICS).write_text(json.dumps(metrics, indent=2) + "\n")
    log.info("wrote %s: %s", out_dir, json.dumps(metrics["precision"]))
    return metrics


def write_example_inputs(ckpt_path: str | Path, name: str, out_dir: str | Path) -> list[Path]:
    """User-facing example inputs of the README (``examples/``) from a run's first test shape:
    ``<name>_test0.obj`` (the shape in the training connectivity), ``<name>_test0.evals.txt``
    (its stored λ1..λk) and, when the dataset has re-meshed variants, ``<name>_test0_<n>v.obj``
    (the coarsest variant of that shape: another connectivity, for super-resolution)."""
    run = open_run(ckpt_path)
    dm = run.datamodule(None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    row = int(dm.split_indices("test")[0])
    with open_dataset(dm.path) as ds:
        vertices = np.asarray(ds.load_vertices(), dtype=np.float64)[row]
        faces = np.asarray(ds.load_faces(), dtype=np.int64)
        evals = np.asarray(ds.evals_for(run.k), dtype=np.float64)[row]
    save_mesh(out_dir / f"{name}_test0.obj", vertices, faces)
    paths = [out_dir / f"{name}_test0.obj"]
    paths.append(write_eigenvalues(out_dir / f"{name}_test0.evals.txt", evals))
    variants = [(len(v.vertices[0]), v) for v in dm.variants.values() if len(v.source_index)]
    for _, variant in sorted(variants, key=lambda item: item[0])[:1]:
        hit = np.flatnonzero(variant.source_index == row)
        if hit.size:
            v, f = variant.vertices[hit[0]], variant.faces[hit[0]]
            save_mesh(out_dir / f"{name}_test0_{len(v)}v.obj", v, f)
            paths.append(out_dir / f"{name}_test0_{len(v)}v.obj")
    return paths


def main(argv=None) -> None:
    from spec2shape.runs.pretrained import PRETRAINED

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ckpt_path")
    parser.add_argument("name", choices=sorted(PRETRAINED))
    parser.add_argument("--command", required=True, help="the training command, for the record")
    parser.add_argument("--machine", required=True, help="where it trained, for the record")
    parser.add_argument("--n-test", type=int, default=8)
    parser.add_argument("--n-train", type=int, default=24)
    parser.add_argument("--examples-dir", help="also write the README's example inputs here")
    args = parser.parse_args(argv)
    os.environ.setdefault("PROJECT_ROOT", os.getcwd())  # ${paths.root_dir} of the run config
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    out = Path(__file__).resolve().parent / args.name
    metrics = export_pretrained(
        args.ckpt_path,
        out,
        command=args.command,
        machine=args.machine,
        n_test=args.n_test,
        n_train=args.n_train,
    )
    print(json.dumps(metrics, indent=2))
    if args.examples_dir:
        for path in write_example_inputs(args.ckpt_path, args.name, args.examples_dir):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
