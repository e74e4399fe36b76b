"""The shipped pretrained models: load by name, decode shipped spectra, README commands.

Every number is checked against something written independently of the loader: the float32
checkpoint's decodes stored before the cast (``reference.npz``), the per-shape errors and
the test metrics recorded by ``export_pretrained`` from the training run, and the dataset's
own spectra (``examples/*.evals.txt``) for ``src/spectrum.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from spec2shape.apps.shape_from_spectrum import decode_spectrum
from spec2shape.errors import InputError
from spec2shape.runs.inputs import read_eigenvalues
from spec2shape.runs.pretrained import (
    PRETRAINED,
    REFERENCE,
    WEIGHTS,
    pretrained_dir,
)
from spec2shape.runs.run import open_run

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT / "src")}


@pytest.fixture(scope="module", params=sorted(PRETRAINED))
def shipped(request):
    return request.param, open_run(pretrained=request.param)


def test_decodes_match_the_float32_checkpoint_and_the_recorded_errors(shipped):
    name, run = shipped
    dm = run.datamodule("test")
    batch = next(iter(dm.test_dataloader()))
    evals, truth = batch["evals"].double().numpy(), batch["vertices"]
    decoded = decode_spectrum(run.model, evals)
    ref = np.load(pretrained_dir(name) / REFERENCE)["decoded_float32"]
    precision = run.metrics["precision"]
    # float16 weights: the decodes move by at most what export measured, and that is small
    # next to the shapes (their RMS radius about the centroid).
    change = np.abs(decoded - ref).max()
    assert change <= precision["max_vertex_change_examples"] * (1 + 1e-3) + 1e-6
    radius = np.sqrt(((ref - ref.mean(axis=1, keepdims=True)) ** 2).sum(-1).mean())
    assert change < 0.02 * radius
    with torch.no_grad():
        err = run.model.reconstruction_error(torch.as_tensor(decoded).float(), truth).numpy()
    np.testing.assert_allclose(err, run.metrics["examples"]["sfs_error_float16"], rtol=1e-4)
    # The stated precision cost: float16 changes the full test error by < 2 %, and the model
    # beats the nearest-neighbour baseline as the training run's summary said.
    f32, f16 = precision["sfs_error_float32"], precision["sfs_error_float16"]
    assert abs(f16 / f32 - 1) < 0.02
    assert run.metrics["test"]["sfs_error"] < run.metrics["test"]["nn_baseline_sfs_error"]
    # The shipped weights really are float16 (the size claim).
    saved = torch.load(pretrained_dir(name) / WEIGHTS, weights_only=True)
    params = {n for n, _ in run.model.named_parameters()}
    assert {saved["state_dict"][n].dtype for n in params} == {torch.float16}


def test_readme_one_liner_decodes_the_example_eigenvalue_file():
    run = open_run(pretrained="ict_face")
    evals = read_eigenvalues(EXAMPLES / "ict_face_test0.evals.txt", run.k)
    face = decode_spectrum(run.model, evals)
    ref = np.load(pretrained_dir("ict_face") / REFERENCE)["decoded_float32"][0]
    assert face.shape == ref.shape
    np.testing.assert_allclose(
        face, ref, atol=run.metrics["precision"]["max_vertex_change_examples"] * 1.001 + 1e-6
    )


def test_unknown_name_and_size_budget():
    with pytest.raises(InputError, match="choose one of"):
        open_run(pretrained="faust")
    shipped = [p for name in PRETRAINED for p in pretrained_dir(name).iterdir()]
    shipped += list(EXAMPLES.iterdir())
    assert sum(p.stat().st_size for p in shipped) <= 12 * 2**20


def test_readme_spectrum_command_reproduces_the_datasets_spectrum(tmp_path):
    mesh = EXAMPLES / "ict_face_test0.obj"
    cmd = [sys.executable, "src/spectrum.py", str(mesh), "--k", "30", "--out", str(tmp_path)]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=ENV, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    (out,) = tmp_path.glob("*.npy")
    # The dataset's λ were computed from float32 vertices, the example OBJ holds them exactly.
    np.testing.assert_allclose(
        np.load(out), read_eigenvalues(EXAMPLES / "ict_face_test0.evals.txt", 30), rtol=1e-6
    )


def test_readme_apply_command_on_the_shipped_model(tmp_path):
    """``apply.py … pretrained=ict_face app.input=<evals file> app.truth=<mesh>``: the error
    of D(π(λ)) against the example mesh is the per-shape error export recorded."""
    cmd = [
        sys.executable, "src/apply.py", "app=shape_from_spectrum", "pretrained=ict_face",
        f"app.input={EXAMPLES / 'ict_face_test0.evals.txt'}",
        f"app.truth={EXAMPLES / 'ict_face_test0.obj'}", f"hydra.run.dir={tmp_path}",
    ]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=ENV, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    recorded = open_run(pretrained="ict_face").metrics["examples"]["sfs_error_float16"][0]
    assert numbers["shape_error"] == pytest.approx(recorded, rel=1e-4)
