# ruff: noqa: E501  (the case tables read best one case per line)
"""Bad inputs to every entry script: one message, a non-zero exit, no traceback (issue 23).

Each case runs an entry script (``src/*.py``, ``data_prep/*.py``) as ``__main__`` in its own
process and checks the exit status, the first line of stderr (the message, naming the file
or key) and that no ``Traceback`` is printed. Starting ~90 interpreters that each import
torch, Lightning and Hydra would take ~10 min on 2 cores, so one helper process
(``python tests/test_cli_errors.py <cases.json> <results.json>``) imports them once and
**forks one child per case**: the child runs the script with ``runpy`` exactly as
``python <script> <args>`` would (``sys.argv``, ``__main__``, its own stdout/stderr, its own
exit status through ``os._exit``); only the interpreter start-up is shared.
``test_fork_harness_matches_a_real_process`` checks that this gives the same status and
stderr as a fresh interpreter for a few cases.

Also here: the inputs that used to give a silently wrong result are refused or warned
(``WARNED``), failed Hydra runs leave no run directory, ``--debug`` / ``HYDRA_FULL_ERROR``
show the traceback, and SIGTERM during training saves a checkpoint that resumes in the same
run directory with no lost steps.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers.datasets import tiny_cfg, write_tiny_dataset
from helpers.spectra import sphere_eigenvalues

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
K = 4  # the tiny checkpoint's k

pytestmark = pytest.mark.slow


# -- fixtures -----------------------------------------------------------------------------------
def _big_dataset(path: Path) -> Path:
    """The tiny dataset's spheres at the next subdivision (162 vertices): another model size."""
    import trimesh

    from spec2shape.data.store import write_dataset

    sphere = trimesh.creation.icosphere(subdivisions=2)
    radius = np.random.default_rng(0).uniform(0.7, 1.3, 24)
    return write_dataset(
        path, vertices=(radius[:, None, None] * np.asarray(sphere.vertices)[None]).astype(np.float32),
        faces=np.asarray(sphere.faces), K=10, split=["train"] * 16 + ["val"] * 4 + ["test"] * 4,
        evals=sphere_eigenvalues(10, radius), attrs={"source": "test", "generator": "icosphere"},
    )  # fmt: skip


def _spoil_evals(src: Path, dst: Path, how: str) -> Path:
    import h5py

    dst.write_bytes(src.read_bytes())
    with h5py.File(dst, "r+") as f:
        evals = f["evals"][...]
        if how == "nan":
            evals[3, 2] = np.nan
        else:
            evals[5, [1, 2]] = evals[5, [2, 1]] + [1.0, -1.0]  # λ2 > λ3
        f["evals"][...] = evals
    return dst


def _write_files(d: Path, sphere_v: np.ndarray, sphere_f: np.ndarray) -> None:
    from spec2shape.geometry.io import save_mesh

    save_mesh(d / "sphere.obj", sphere_v, sphere_f)
    (d / "sphere.weird").write_bytes((d / "sphere.obj").read_bytes())
    (d / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    (d / "inf.obj").write_text("v 0 0 0\nv 1 0 0\nv inf 1 0\nf 1 2 3\n")
    (d / "badidx.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    (d / "garbage.obj").write_bytes(b"\x00\x01garbage\xff")
    (d / "empty.obj").write_text("")
    (d / "adir").mkdir()
    square = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    save_mesh(d / "nonmanifold.obj", square, np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]))
    save_mesh(d / "two.obj", np.vstack([sphere_v, sphere_v + 5]), np.vstack([sphere_f, sphere_f + len(sphere_v)]))  # fmt: skip
    # A closed sphere written with its two halves' shared vertices duplicated (a split seam).
    half = sphere_v[sphere_f].mean(1)[:, 0] > 0
    parts, faces, offset = [], [], 0
    for mask in (half, ~half):
        used = np.unique(sphere_f[mask])
        remap = np.full(len(sphere_v), -1)
        remap[used] = offset + np.arange(len(used))
        parts.append(sphere_v[used])
        faces.append(remap[sphere_f[mask]])
        offset += len(used)
    save_mesh(d / "seam.obj", np.vstack(parts), np.vstack(faces))
    rng = np.random.default_rng(0)
    np.save(d / "cloud.npy", sphere_v + 1e-3 * rng.normal(size=sphere_v.shape))
    np.savetxt(d / "cloud.xyz", sphere_v)
    np.save(d / "good.npy", np.array([2.0, 2.0, 2.0, 6.0, 6.0]))
    np.savetxt(d / "good.txt", [2.0, 2.0, 2.0, 6.0, 6.0])
    np.save(d / "nan.npy", np.array([1.0, np.nan, 3, 4, 5]))
    np.save(d / "inf.npy", np.array([1.0, np.inf, 3, 4, 5]))
    np.save(d / "neg.npy", np.array([-1.0, 2, 3, 4, 5]))
    np.save(d / "short.npy", np.array([1.0, 2]))
    np.save(d / "desc.npy", np.array([5.0, 4, 3, 2, 1]))
    np.savetxt(d / "desc.txt", [5.0, 4, 3, 2, 1])
    np.save(d / "zero.npy", np.array([0.0, 1, 2, 3, 4]))
    np.save(d / "far.npy", np.array([50.0, 60, 70, 80, 90]))
    np.save(d / "matrix.npy", np.ones((3, 4, 5)))
    (d / "bad.txt").write_text("a b c\n")
    (d / "text.h5").write_text("hello\n")
    (d / "random.ckpt").write_bytes(rng.bytes(1000))
    (d / "afile.txt").write_text("a file where a folder is expected\n")
    pinched = sphere_v.copy()
    pinched[1] = pinched[0]  # vertex 1 moved onto vertex 0: one surface touching itself
    save_mesh(d / "pinched.obj", pinched, sphere_f)
    (d / "meshes").mkdir()
    for name in ("a.obj", "b.obj"):
        save_mesh(d / "meshes" / name, sphere_v, sphere_f)


def _read_only_dir(d: Path) -> Path:
    """A folder this process cannot write in: chmod 555, or /sys for root (who ignores it)."""
    ro = d / "read_only"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        (ro / "probe").write_text("")
    except OSError:
        return ro
    (ro / "probe").unlink()
    return Path("/sys")  # root: not writable even so (EACCES)


def _unreadable_file(d: Path) -> Path | None:
    """A mesh file this process cannot read: chmod 000, or for root a symlink to a
    write-only sysfs file; None where neither exists."""
    path = d / "unreadable.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path.chmod(0)
    try:
        path.read_bytes()
    except OSError:
        return path
    path.unlink()
    rescan = Path("/sys/bus/pci/rescan")
    try:
        rescan.read_bytes()
    except OSError:
        path.symlink_to(rescan)
        return path
    return None


def _trained_epochs(src: Path, dst: Path, epochs: int) -> Path:
    """``src`` as if it had trained ``epochs`` epochs (the fit loop's progress edited)."""
    import torch

    ckpt = torch.load(src, map_location="cpu", weights_only=False)
    ckpt["epoch"] = epochs - 1
    for key in ("total", "current"):
        ckpt["loops"]["fit_loop"]["epoch_progress"][key]["processed"] = epochs
    torch.save(ckpt, dst)
    return dst


@pytest.fixture(scope="module")
def fx(tmp_path_factory):
    """Files, a tiny dataset (42-vertex spheres) and a checkpoint trained on it (1 epoch)."""
    import trimesh
    from omegaconf import OmegaConf

    from spec2shape.training import train

    d = tmp_path_factory.mktemp("cli")
    tiny = write_tiny_dataset(d / "tiny.h5")  # 42-vertex spheres
    _big_dataset(d / "big.h5")
    _spoil_evals(tiny, d / "nan_evals.h5", "nan")
    _spoil_evals(tiny, d / "unsorted_evals.h5", "unsorted")
    sphere = trimesh.creation.icosphere(subdivisions=2)
    _write_files(d, np.asarray(sphere.vertices), np.asarray(sphere.faces))
    run = d / "run"
    cfg = tiny_cfg(tiny, run, f"model.k={K}", "trainer.max_epochs=1", "test=false", "logger=csv")
    train(cfg)
    (run / ".hydra").mkdir()
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    ckpt = run / "checkpoints" / "last.ckpt"
    data = (ckpt.read_bytes(), ckpt.stat().st_size)
    (d / "trunc.ckpt").write_bytes(data[0][: data[1] // 2])
    _trained_epochs(ckpt, d / "epoch3.ckpt", 3)
    (d / "spectra_copy.h5").write_bytes(tiny.read_bytes())  # compute-spectra-k-huge
    return {"d": d, "tiny": tiny, "ckpt": ckpt, "logs": d / "logs", "ro": _read_only_dir(d),
            "unreadable": _unreadable_file(d)}  # fmt: skip


# -- the table ----------------------------------------------------------------------------------
SPECTRUM, APPLY, TRAIN, EVAL, EXPLORE = (
    "src/spectrum.py", "src/apply.py", "src/train.py", "src/eval.py", "src/explore.py"
)  # fmt: skip
REPORT, SHIFT = "src/report.py", "src/shift_report.py"
HYDRA_USER = 2  # our errors; Hydra's own composition errors exit 1 (its convention)

# (id, script, args, exit status, text of the first stderr line). "{d}" is the files'
# directory, "{ckpt}" the tiny checkpoint, "{tiny}" its dataset; Hydra cases get
# paths.log_dir. An expected "error:" in the last line marks argparse's own usage errors.
CASES = [
    # spectrum.py
    ("spectrum-nan", SPECTRUM, "{d}/nan.obj --k 4", 2, "nan.obj: 1 vertices have NaN or infinite"),
    ("spectrum-inf", SPECTRUM, "{d}/inf.obj --k 4", 2, "inf.obj: 1 vertices have NaN or infinite"),
    ("spectrum-empty", SPECTRUM, "{d}/empty.obj", 2, "empty.obj is empty (0 bytes)"),
    ("spectrum-garbage", SPECTRUM, "{d}/garbage.obj", 2, "garbage.obj: no 'f' lines found"),
    ("spectrum-nonmanifold", SPECTRUM, "{d}/nonmanifold.obj", 2, "non-manifold edges"),
    ("spectrum-bad-face", SPECTRUM, "{d}/badidx.obj", 2, "badidx.obj:4: face index '9'"),
    ("spectrum-k0", SPECTRUM, "{d}/sphere.obj --k 0", 2, "--k=0 is out of range"),
    ("spectrum-k-neg", SPECTRUM, "{d}/sphere.obj --k -3", 2, "--k=-3 is out of range"),
    ("spectrum-k-dofs", SPECTRUM, "{d}/sphere.obj --k 5000", 2, "k=5000 is too large"),
    ("spectrum-dir", SPECTRUM, "{d}/adir", 2, "adir is a directory; pass a mesh file"),
    ("spectrum-missing", SPECTRUM, "{d}/missing.obj", 2, "missing.obj does not exist"),
    ("spectrum-ext", SPECTRUM, "{d}/sphere.weird", 2, "unsupported mesh format '.weird'"),
    ("spectrum-seam", SPECTRUM, "{d}/seam.obj", 2, "lie exactly on another vertex"),
    ("spectrum-two", SPECTRUM, "{d}/two.obj", 2, "2 connected components"),
    ("spectrum-order", SPECTRUM, "{d}/sphere.obj --order 5", 2, "error: argument --order"),
    ("spectrum-k-text", SPECTRUM, "{d}/sphere.obj --k abc", 2, "error: argument --k"),
    ("spectrum-out-file", SPECTRUM, "{d}/sphere.obj --out {d}/afile.txt", 2, "--out={d}/afile.txt is a file, not a folder"),
    ("spectrum-out-read-only", SPECTRUM, "{d}/sphere.obj --out {ro}/evals", 2, "cannot write in {ro}"),
    ("spectrum-unreadable", SPECTRUM, "{unreadable}", 2, "unreadable.obj cannot be read"),
    # apply.py
    ("apply-missing", APPLY, "ckpt_path={ckpt} app.input={d}/missing.obj", 2, "missing.obj' does not exist"),
    ("apply-test-range", APPLY, "ckpt_path={ckpt} app.input=test:99999", 2, "test:99999 is out of range"),
    ("apply-test-text", APPLY, "ckpt_path={ckpt} app.input=test:abc", 2, "write test-set inputs as test:<index>"),
    ("apply-nan", APPLY, "ckpt_path={ckpt} app.input={d}/nan.npy", 2, "nan.npy: 1 eigenvalues are NaN or infinite"),
    ("apply-inf", APPLY, "ckpt_path={ckpt} app.input={d}/inf.npy", 2, "inf.npy: 1 eigenvalues are NaN or infinite"),
    ("apply-negative", APPLY, "ckpt_path={ckpt} app.input={d}/neg.npy", 2, "neg.npy: 1 eigenvalues are negative"),
    ("apply-short", APPLY, "ckpt_path={ckpt} app.input={d}/short.npy", 2, "holds 2 eigenvalues but the model needs k=4"),
    ("apply-descending", APPLY, "ckpt_path={ckpt} app.input={d}/desc.npy", 2, "desc.npy: eigenvalues are not ascending"),
    ("apply-descending-txt", APPLY, "ckpt_path={ckpt} app.input={d}/desc.txt", 2, "desc.txt: eigenvalues are not ascending"),
    ("apply-lambda0", APPLY, "ckpt_path={ckpt} app.input={d}/zero.npy", 2, "starts with λ0 = 0"),
    ("apply-bad-txt", APPLY, "ckpt_path={ckpt} app.input={d}/bad.txt", 2, "bad.txt: could not be read as eigenvalues"),
    ("apply-3d-npy", APPLY, "ckpt_path={ckpt} app.input={d}/matrix.npy", 2, "matrix.npy: expected a non-empty (p, 3) point array"),
    ("apply-ext", APPLY, "ckpt_path={ckpt} app.input={d}/sphere.weird", 2, "unknown input type 'weird'"),
    ("apply-dir", APPLY, "ckpt_path={ckpt} app.input={d}/adir", 2, "adir is a directory"),
    ("apply-empty", APPLY, "ckpt_path={ckpt} app.input={d}/empty.obj", 2, "empty.obj is empty"),
    ("apply-nan-mesh", APPLY, "ckpt_path={ckpt} app.input={d}/nan.obj", 2, "nan.obj: 1 vertices have NaN"),
    ("apply-random-ckpt", APPLY, "ckpt_path={d}/random.ckpt", 2, "random.ckpt is not a PyTorch checkpoint"),
    ("apply-truncated-ckpt", APPLY, "ckpt_path={d}/trunc.ckpt", 2, "is not a readable PyTorch checkpoint"),
    ("apply-missing-ckpt", APPLY, "ckpt_path={d}/nope.ckpt", 2, "nope.ckpt' does not exist"),
    ("apply-dir-ckpt", APPLY, "ckpt_path={d}/adir", 2, "adir' is a directory"),
    ("apply-no-ckpt", APPLY, "app.input=test:0", 2, "ckpt_path is required"),
    ("apply-decimate-0", APPLY, "ckpt_path={ckpt} app.input={d}/sphere.obj app.decimate=0", 2, "app.decimate=0 is out of range"),
    ("apply-decimate-neg", APPLY, "ckpt_path={ckpt} app.input={d}/sphere.obj app.decimate=-5", 2, "app.decimate=-5 is out of range"),
    ("apply-decimate-text", APPLY, "ckpt_path={ckpt} app.decimate=abc", 2, "app.decimate='abc': expected an integer"),
    ("apply-steps", APPLY, "ckpt_path={ckpt} app=style_transfer app.steps=-1", 2, "app.steps=-1 is out of range"),
    ("apply-grid-n", APPLY, "ckpt_path={ckpt} app=exploration app.n=0", 2, "app.n=0 is out of range"),
    ("apply-data-path", APPLY, "ckpt_path={ckpt} data.path={d}/missing.h5", 2, "missing.h5 does not exist"),
    ("apply-old-spelling", APPLY, "ckpt_path={ckpt} data_path={d}/tiny.h5", 2, "data_path=" ),
    ("apply-unknown-app", APPLY, "ckpt_path={ckpt} app=nope", 1, "Could not find 'app/nope'"),
    ("apply-log-dir-file", APPLY, "ckpt_path={ckpt} paths.log_dir={d}/afile.txt", 2, "paths.log_dir={d}/afile.txt is a file, not a folder"),
    ("apply-log-dir-read-only", APPLY, "ckpt_path={ckpt} paths.log_dir={ro}/logs", 2, "cannot write in {ro}"),
    ("apply-empty-input", APPLY, "ckpt_path={ckpt} app.input=", 2, "app.input is empty; pass a value"),
    ("apply-ckpt-and-pretrained", APPLY, "ckpt_path={ckpt} pretrained=synthetic", 2, "and pretrained=synthetic both name a model"),
    ("apply-grid-memory", APPLY, "ckpt_path={ckpt} app=exploration app.n=100000", 2, "app.n=100000: an 100000 × 100000 grid of 42-vertex shapes needs about"),
    # train.py
    ("train-k-text", TRAIN, "data.path={tiny} model.k=abc", 2, "model.k='abc': expected an integer"),
    ("train-k0", TRAIN, "data.path={tiny} model.k=0", 2, "model.k=0 is out of range"),
    ("train-k-fraction", TRAIN, "data.path={tiny} model.k=2.5", 2, "model.k=2.5: expected an integer"),
    ("train-k-stored", TRAIN, "data.path={tiny} model.k=50", 2, "tiny.h5"),
    ("train-k-mismatch", TRAIN, "data.path={tiny} model.k=4 data.k=3", 2, "model.k=4 but data.k=3"),
    ("train-text-file", TRAIN, "data.path={d}/text.h5", 2, "text.h5 (6 bytes) cannot be read as an HDF5"),
    ("train-missing-data", TRAIN, "data.path={d}/typo.h5", 2, "typo.h5 does not exist"),
    ("train-dir-data", TRAIN, "data.path={d}/adir", 2, "adir"),
    ("train-nan-evals", TRAIN, "data.path={d}/nan_evals.h5 model.k=4", 2, "nan_evals.h5"),
    ("train-unsorted-evals", TRAIN, "data.path={d}/unsorted_evals.h5 model.k=4", 2, "unsorted_evals.h5"),
    ("train-batch-0", TRAIN, "data.path={tiny} model.k=4 data.batch_size=0", 2, "data.batch_size=0 is out of range"),
    ("train-batch-neg", TRAIN, "data.path={tiny} model.k=4 data.batch_size=-2", 2, "data.batch_size=-2 is out of range"),
    ("train-epochs-neg", TRAIN, "data.path={tiny} model.k=4 trainer.max_epochs=-1", 2, "trainer.max_epochs=-1 is out of range"),
    ("train-epochs-0", TRAIN, "data.path={tiny} model.k=4 trainer.max_epochs=0", 2, "trainer.max_epochs=0 is out of range"),
    ("train-epochs-text", TRAIN, "data.path={tiny} model.k=4 trainer.max_epochs=abc", 2, "trainer.max_epochs='abc'"),
    ("train-epochs-null", TRAIN, "data.path={tiny} model.k=4 trainer.max_epochs=null", 2, "would train forever"),
    ("train-resume-random", TRAIN, "data.path={tiny} model.k=4 ckpt_path={d}/random.ckpt", 2, "random.ckpt is not a PyTorch checkpoint"),
    ("train-unknown-key", TRAIN, "foo.bar=1", 1, "Could not override 'foo.bar'"),
    ("train-unknown-group", TRAIN, "data=nope", 1, "Could not find 'data/nope'"),
    ("train-log-dir-file", TRAIN, "data.path={tiny} model.k=4 paths.log_dir={d}/afile.txt", 2, "paths.log_dir={d}/afile.txt is a file, not a folder"),
    ("train-log-dir-below-file", TRAIN, "data.path={tiny} model.k=4 paths.log_dir={d}/afile.txt/logs", 2, "{d}/afile.txt is a file, so the folder cannot be created"),
    ("train-log-dir-read-only", TRAIN, "data.path={tiny} model.k=4 paths.log_dir={ro}/logs", 2, "cannot write in {ro}"),
    ("train-lr-negative", TRAIN, "data.path={tiny} model.k=4 model.optimizer.lr=-1", 2, "model.optimizer.lr=-1 is out of range: expected a number > 0"),
    ("train-seed-text", TRAIN, "data.path={tiny} model.k=4 seed=abc", 2, "seed='abc': expected an integer"),
    ("train-threads-0", TRAIN, "data.path={tiny} model.k=4 num_threads=0", 2, "num_threads=0 is out of range"),
    ("train-threads-neg", TRAIN, "data.path={tiny} model.k=4 num_threads=-1", 2, "num_threads=-1 is out of range"),
    ("train-bool-text", TRAIN, "data.path={tiny} model.k=4 model.use_rho=maybe", 2, "model.use_rho='maybe': expected a boolean"),
    ("train-prep-bool-text", TRAIN, "data.prepare.options.overwrite=maybe", 2, "data.prepare.options.overwrite='maybe': expected a boolean"),
    ("train-data-dir-file", TRAIN, "", 2, "{d}/afile.txt is a file, so the file cannot be created below it"),
    ("train-resume-other-k", TRAIN, "data.path={tiny} model.k=3 ckpt_path={ckpt}", 2, "was trained with model.k=4, but this run has model.k=3; pass model.k=4"),
    ("train-resume-other-model", TRAIN, "data.path={tiny} model.k=4 model=pointnet ckpt_path={ckpt}", 2, "holds another model: its encoder is"),
    ("train-resume-other-size", TRAIN, "data.path={tiny} model.k=4 model.latent_dim=8 ckpt_path={ckpt}", 2, "holds another model: encoder."),
    ("train-resume-epochs", TRAIN, "data.path={tiny} model.k=4 trainer.max_epochs=2 ckpt_path={d}/epoch3.ckpt", 2, "has already trained 3 epochs, more than trainer.max_epochs=2"),
    ("train-gpu-without-gpu", TRAIN, "data.path={tiny} model.k=4 trainer.accelerator=gpu", 2, "no usable CUDA GPU (torch.cuda.is_available() is False); run on the CPU with trainer=cpu"),
    # eval.py
    ("eval-other-dataset", EVAL, "ckpt_path={ckpt} data.path={d}/big.h5", 2, "big.h5: shapes with n_vertices=162, but"),
    ("eval-missing-ckpt", EVAL, "ckpt_path={d}/nope.ckpt", 2, "nope.ckpt' does not exist"),
    ("eval-random-ckpt", EVAL, "ckpt_path={d}/random.ckpt", 2, "random.ckpt is not a PyTorch checkpoint"),
    ("eval-missing-data", EVAL, "ckpt_path={ckpt} data.path={d}/moved.h5", 2, "moved.h5 does not exist"),
    ("eval-seed-text", EVAL, "ckpt_path={ckpt} seed=abc", 2, "seed='abc': expected an integer"),
    ("apply-threads-neg", APPLY, "ckpt_path={ckpt} num_threads=-1", 2, "num_threads=-1 is out of range"),
    ("eval-gpu-without-gpu", EVAL, "ckpt_path={ckpt} trainer.accelerator=gpu", 2, "no usable CUDA GPU (torch.cuda.is_available() is False); run on the CPU with trainer=cpu"),
    # explore.py
    ("explore-port-text", EXPLORE, "ckpt_path={ckpt} explore.port=abc", 2, "explore.port='abc'"),
    ("explore-port-range", EXPLORE, "ckpt_path={ckpt} explore.port=99999", 2, "explore.port=99999 is out of range"),
    ("explore-port-0", EXPLORE, "ckpt_path={ckpt} explore.port=0", 2, "explore.port=0 is out of range"),
    ("explore-missing-ckpt", EXPLORE, "ckpt_path={d}/nope.ckpt", 2, "nope.ckpt' does not exist"),
    ("explore-unknown-pretrained", EXPLORE, "pretrained=nope", 2, "pretrained='nope' is not a shipped model"),
    ("apply-unknown-pretrained", APPLY, "pretrained=nope", 2, "pretrained='nope' is not a shipped model"),
    ("explore-missing-data", EXPLORE, "ckpt_path={ckpt} data.path={d}/moved.h5", 2, "moved.h5 does not exist"),
    ("explore-other-dataset", EXPLORE, "ckpt_path={ckpt} data.path={d}/big.h5", 2, "big.h5: shapes with n_vertices=162"),
    ("explore-ckpt-and-pretrained", EXPLORE, "ckpt_path={ckpt} pretrained=synthetic", 2, "and pretrained=synthetic both name a model"),
    ("explore-bad-host", EXPLORE, "ckpt_path={ckpt} explore.host=999.1.1.1", 2, "explore.host=999.1.1.1: not an address or host name"),
    ("explore-gain-order", EXPLORE, "ckpt_path={ckpt} explore.gain_range=[1.5,0.5]", 2, "the minimum 1.5 is above the maximum 0.5"),
    # report.py, shift_report.py
    ("report-no-results", REPORT, "runs=[{d}/adir]", 2, "adir: no shape_from_spectrum.csv found"),
    ("report-no-runs", REPORT, "", 2, "runs=[dir_or_glob,...] is required"),
    ("report-unknown-key", REPORT, "runs=[{d}/adir] foo=1", 2, "unknown keys ['foo']"),
    ("report-k-text", REPORT, "runs=[{d}/adir] table1_k=abc", 2, "table1_k='abc'"),
    ("report-out-file", REPORT, "runs=[{d}/adir] out={d}/afile.txt", 2, "out={d}/afile.txt is a file, not a folder"),
    ("report-length-unit-text", REPORT, "runs=[{d}/adir] length_unit_m=abc", 2, "length_unit_m='abc': expected a number > 0"),
    ("shift-no-groups", SHIFT, "", 2, "groups={label:[dir_or_glob,...],...} is required"),
    ("shift-no-results", SHIFT, "groups={{a:[{d}/adir]}}", 2, "adir"),
    # data_prep
    ("synthetic-huge", "data_prep/synthetic.py", "--out {d}/huge.h5 --n-rings 10000 --n-around 1000 --n-shapes 1", 2, "10,000,000 vertices per shape"),
    ("synthetic-n0", "data_prep/synthetic.py", "--out {d}/zero.h5 --n-shapes 0", 2, "--n-shapes=0 is out of range"),
    ("synthetic-no-out", "data_prep/synthetic.py", "", 2, "error: the following arguments are required: --out"),
    ("spectra-missing", "data_prep/compute_spectra.py", "{d}/missing.h5", 2, "missing.h5"),
    ("spectra-text", "data_prep/compute_spectra.py", "{d}/text.h5", 2, "text.h5 (6 bytes) cannot be read"),
    ("spectra-k-huge", "data_prep/compute_spectra.py", "{d}/spectra_copy.h5 --overwrite-evals --k 100000", 2, "--k 100000 is too large: a shape of 42 vertices has 362 degrees of freedom"),
    ("synthetic-out-proc", "data_prep/synthetic.py", "--out /proc/spec2shape/s.h5 --n-shapes 2", 2, "cannot write in /proc"),
    ("synthetic-out-read-only", "data_prep/synthetic.py", "--out {ro}/s.h5 --n-shapes 2", 2, "cannot write in {ro}"),
    ("synthetic-out-folder", "data_prep/synthetic.py", "--out {d}/adir --n-shapes 2", 2, "--out={d}/adir is a folder, not a file"),
    ("mesh-folder-split-text", "data_prep/mesh_folder.py", "{d}/meshes --pattern *.obj --out {d}/mf.h5 --length-unit m --split abc", 2, "--split abc: expected three fractions"),
    ("mesh-folder-split-sum", "data_prep/mesh_folder.py", "{d}/meshes --pattern *.obj --out {d}/mf.h5 --length-unit m --split 0.5,0.6,0.1", 2, "the fractions sum to 1.2, not 1"),
    ("mesh-folder-out-proc", "data_prep/mesh_folder.py", "{d}/meshes --pattern *.obj --out /proc/mf.h5 --length-unit m", 2, "cannot write in /proc"),
    ("mesh-folder-missing", "data_prep/mesh_folder.py", "{d}/nowhere --out {d}/mf.h5 --length-unit m", 2, "nowhere"),
    ("ict-missing", "data_prep/ict_facekit.py", "--raw-dir {d}/nowhere --out {d}/ict.h5", 2, "nowhere"),
    ("smal-missing", "data_prep/smal.py", "--model {d}/no.pkl --data {d}/no_data.pkl --out {d}/smal.h5", 2, "no.pkl"),
    ("coma-missing", "data_prep/coma.py", "raw {d}/nowhere --out {d}/coma.h5", 2, "nowhere"),
    ("shapenet-missing", "data_prep/shapenet_wt.py", "{d}/nowhere --out {d}/sn.h5", 2, "nowhere"),
]  # fmt: skip

# Inputs that used to give a silently wrong result and are now accepted with a warning.
WARNED = [
    ("apply-far-spectrum", APPLY, "ckpt_path={ckpt} app.input={d}/far.npy", "far.npy: its spectrum is outside the training range"),
    ("apply-seam", APPLY, "ckpt_path={ckpt} app.input={d}/seam.obj", "lie exactly on another vertex"),
    ("apply-two-pieces", APPLY, "ckpt_path={ckpt} app.input={d}/two.obj", "kept the largest, 162 of 324 vertices"),
    ("apply-pinched", APPLY, "ckpt_path={ckpt} app.input={d}/pinched.obj", "(first: vertex 1 at the position of vertex 0): the surface touches itself"),
    ("spectrum-pinched", SPECTRUM, "{d}/pinched.obj --k 3 --out {d}/pinched_out", "(first: vertex 1 at the position of vertex 0): the surface touches itself"),
    # The README's own example: a closed surface, no app.config or app.boundary override.
    ("apply-isospectralize-defaults", APPLY, "app=isospectralize app.source={d}/sphere.obj app.target={d}/good.npy app.k=5", "isospectralize: wrote 3 files"),
]  # fmt: skip

# Environment variables of some cases.
CASE_ENV = {"train-data-dir-file": {"SPEC2SHAPE_DATA_DIR": "{d}/afile.txt"}}

HYDRA_SCRIPTS = {TRAIN, EVAL, APPLY, EXPLORE}


def _fill(text: str, fx) -> str:
    return text.format(d=fx["d"], ckpt=fx["ckpt"], tiny=fx["tiny"], ro=fx["ro"],
                       unreadable=fx["unreadable"])  # fmt: skip


def _argv(script: str, args: str, fx) -> list[str]:
    argv = _fill(args, fx).split()
    if script in HYDRA_SCRIPTS and not any(a.startswith("paths.log_dir=") for a in argv):
        argv.append(f"paths.log_dir={fx['logs']}")
    return argv


def _env() -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT / "src")}
    for key in ("HYDRA_FULL_ERROR", "SPEC2SHAPE_DEBUG"):
        env.pop(key, None)
    return env


def _run_cases(cases: list[tuple[str, str, list[str], dict]], tmp: Path) -> dict[str, dict]:
    """Run (id, script, argv, extra environment) cases through the forking helper."""
    spec = tmp / "cases.json"
    out = tmp / "results.json"
    spec.write_text(json.dumps(cases))
    res = subprocess.run(
        [PY, __file__, str(spec), str(out)], cwd=ROOT, env=_env(), capture_output=True,
        text=True, timeout=1200,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(out.read_text())


def _first_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    return lines[0] if lines else ""


@pytest.fixture(scope="module")
def results(fx, tmp_path_factory):
    cases = [
        (cid, script, _argv(script, args, fx),
         {key: _fill(value, fx) for key, value in CASE_ENV.get(cid, {}).items()})
        for cid, script, args, *_ in CASES + WARNED
    ]  # fmt: skip
    cases += [
        ("debug-flag", SPECTRUM, [f"{fx['d']}/nan.obj", "--debug"], {}),
        ("debug-hydra", TRAIN, _argv(TRAIN, "data.path={tiny} model.k=abc", fx), {"HYDRA_FULL_ERROR": "1"}),
    ]  # fmt: skip
    t0 = time.perf_counter()
    out = _run_cases(cases, tmp_path_factory.mktemp("results"))
    print(f"{len(cases)} CLI cases in {time.perf_counter() - t0:.0f} s")
    return out


def test_the_table_covers_every_entry_script():
    scripts = {script for _, script, *_ in CASES}
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)
    assert {SPECTRUM, APPLY, TRAIN, EVAL, EXPLORE, REPORT, SHIFT} <= scripts
    assert {f"data_prep/{p.name}" for p in (ROOT / "data_prep").glob("*.py")} <= scripts


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_message(results, case, fx):
    cid, script, _, status, text = case
    if cid == "spectrum-unreadable" and fx["unreadable"] is None:
        pytest.skip("no file this process cannot read (root, and no write-only sysfs file)")
    if cid in ("train-gpu-without-gpu", "eval-gpu-without-gpu"):
        import torch

        if torch.cuda.is_available():
            pytest.skip("this machine has a CUDA GPU")
    for key in ("d", "ro", "ckpt", "tiny", "unreadable"):  # (texts may hold other braces)
        text = text.replace(f"{{{key}}}", str(fx[key]))
    r = results[cid]
    stderr = r["stderr"]
    assert "Traceback" not in stderr + r["stdout"], stderr[-2000:]
    assert r["rc"] == status, stderr[-2000:]
    if text.startswith("error: "):  # argparse's usage error: usage lines, then the error
        assert text in stderr.strip().splitlines()[-1], stderr
        return
    first = _first_line(stderr)
    if status == HYDRA_USER:
        prog = Path(script).stem
        assert first.startswith(f"{prog}: error: "), stderr[-2000:]
    assert text in first, stderr[-2000:]


@pytest.mark.parametrize("case", WARNED, ids=[c[0] for c in WARNED])
def test_formerly_silent_inputs_warn(results, case):
    cid, _, _, text = case
    r = results[cid]
    assert "Traceback" not in r["stderr"] + r["stdout"], r["stderr"][-2000:]
    assert r["rc"] == 0, r["stderr"][-2000:]
    assert text in r["stderr"] + r["stdout"], r["stderr"][-2000:]


def test_a_mistyped_data_path_generates_nothing(results, fx):
    assert results["train-missing-data"]["rc"] == 2
    assert "only the default" in results["train-missing-data"]["stderr"].lower()
    assert not (fx["d"] / "typo.h5").exists()
    assert not (fx["d"] / "huge.h5").exists() and not (fx["d"] / "zero.h5").exists()


def test_failed_runs_leave_no_run_directory(results, fx):
    logs = fx["logs"]
    for task in ("train", "eval", "explore"):
        assert not list((logs / task / "runs").glob("*")), task
    # Only the warned (successful) apply runs stay; every failed one was moved aside.
    assert len(list((logs / "apply" / "runs").glob("*"))) == sum(c[1] == APPLY for c in WARNED)
    failed = list((logs / "failed").glob("*/*"))
    assert len(failed) >= 50 and all((f / ".hydra").is_dir() for f in failed)
    moved = results["train-k0"]["stderr"].splitlines()[-1]
    assert f"moved to {logs / 'failed' / 'train'}" in moved


def test_a_refused_k_leaves_the_stored_spectra_intact(results, fx):
    import h5py

    assert results["spectra-k-huge"]["rc"] == 2
    with h5py.File(fx["tiny"]) as before, h5py.File(fx["d"] / "spectra_copy.h5") as after:
        np.testing.assert_array_equal(after["evals"][()], before["evals"][()])
        assert after["evals_done"][()].all() and after["evals"].shape == (24, 10)


def test_a_pinched_sphere_warns_and_its_spectrum_is_the_pinched_one(caplog):
    """Icosphere (162 vertices) with vertex 1 moved onto vertex 0: λ1 drops from 2.04 (the
    unit sphere's analytic λ1 is 2) to 1.73, and the warning names both vertices."""
    import logging

    import trimesh

    from spec2shape.spectral import mesh_spectrum

    sphere = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    with caplog.at_level(logging.WARNING):
        intact = mesh_spectrum(v, f, k=3, source="sphere")
    assert not caplog.records
    np.testing.assert_allclose(intact, 2.0, rtol=0.025)  # l(l+1) = 2 for l = 1
    pinched = v.copy()
    pinched[1] = pinched[0]
    with caplog.at_level(logging.WARNING):
        lam = mesh_spectrum(pinched, f, k=3, source="pinched")
    assert lam[0] < 0.9 * intact[0] and abs(lam[0] - 1.733) < 0.01
    (record,) = caplog.records
    assert "pinched: 1 vertices of one connected surface" in record.getMessage()
    assert "vertex 1 at the position of vertex 0" in record.getMessage()


def test_isospectralize_boundary_follows_the_mesh():
    import trimesh
    from omegaconf import OmegaConf

    from spec2shape.apps.drivers.isospectralize import _boundary, _config
    from spec2shape.errors import ConfigError

    app = OmegaConf.load(ROOT / "conf" / "app" / "isospectralize.yaml")
    assert app.boundary is None and not app.config  # the defaults
    sphere = np.asarray(trimesh.creation.icosphere(subdivisions=1).faces)
    disc = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])  # a fan: boundary 1-2-3-4
    assert _boundary(app, False, sphere) == "neumann"  # closed surface
    assert _boundary(app, True, disc) == "dirichlet"  # planar: the clamped drum
    assert _config(app, False, _boundary(app, False, sphere)).evals == (int(app.k),)
    assert _config(app, True, _boundary(app, True, disc)).boundary == "dirichlet"
    app.boundary = "neumann"
    assert _boundary(app, True, disc) == "neumann"  # as configured
    app.boundary = "dirichlet"
    with pytest.raises(ConfigError, match="surface method matches Neumann"):
        _config(app, False, _boundary(app, False, sphere))


def test_split_fractions():
    from spec2shape.errors import ConfigError
    from spec2shape.sources.cli import split_fractions

    assert split_fractions("0.8,0.1,0.1") == [0.8, 0.1, 0.1]
    assert split_fractions("0.333,0.333,0.333") == [0.333] * 3  # within 1e-3 of 1
    for bad, text in [("0.5,0.6,0.1", "sum to 1.2"), ("0.5,0.4", "got 2"),
                      ("a,b,c", "expected a number"), ("1.2,-0.1,-0.1", "out of range")]:  # fmt: skip
        with pytest.raises(ConfigError, match=text):
            split_fractions(bad)


def test_ctrl_c_in_data_prep_is_one_line_and_status_130(tmp_path):
    out = tmp_path / "s.h5"
    # The child gets SIGINT's default action even when this process inherited "ignore" (a
    # shell starts background jobs with SIGINT ignored, and Python then never installs its
    # KeyboardInterrupt handler): what is tested is the script's Ctrl-C, not the caller's.
    proc = subprocess.Popen(
        [PY, "data_prep/synthetic.py", "--out", str(out), "--n-shapes", "400", "--workers", "1",
         "--no-progress"],
        cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        deadline = time.time() + 240
        while not out.exists():  # the shapes are written: the spectra are being computed
            assert proc.poll() is None and time.time() < deadline, proc.communicate()[1][-3000:]
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr[-3000:]
    assert "Traceback" not in stdout + stderr and "KeyboardInterrupt" not in stderr
    assert stderr.strip().splitlines()[-1].startswith("synthetic: interrupted (Ctrl-C)")


def test_debug_shows_the_traceback(results):
    for cid in ("debug-flag", "debug-hydra"):  # --debug, HYDRA_FULL_ERROR=1
        res = results[cid]
        assert res["rc"] == 1 and "Traceback" in res["stderr"], res["stderr"]
    assert "InputError: " in results["debug-flag"]["stderr"]
    assert "ConfigError: model.k='abc'" in results["debug-hydra"]["stderr"]


def test_fork_harness_matches_a_real_process(results, fx):
    for cid in ("apply-descending", "train-unknown-key"):  # ours and Hydra's own error
        script, args = next((c[1], c[2]) for c in CASES if c[0] == cid)
        real = subprocess.run(
            [PY, script, *_argv(script, args, fx)], cwd=ROOT, env=_env(), capture_output=True,
            text=True, timeout=300,
        )  # fmt: skip
        assert real.returncode == results[cid]["rc"]
        assert _first_line(real.stderr) == _first_line(results[cid]["stderr"])


def test_an_unexpected_error_keeps_its_traceback():
    from spec2shape.cli import user_errors
    from spec2shape.errors import InputError

    with pytest.raises(RuntimeError, match="a bug"), user_errors("x", argv=[]):
        raise RuntimeError("a bug")
    with pytest.raises(SystemExit) as stop, user_errors("x", argv=[]):
        raise InputError("bad file")
    assert stop.value.code == 2


def test_sigterm_saves_a_checkpoint_and_resume_continues_the_same_run(fx, tmp_path):
    logs = tmp_path / "logs"
    base = [PY, TRAIN, f"data.path={fx['tiny']}", "data.batch_size=8", f"model.k={K}",
            "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
            "test=false", f"paths.log_dir={logs}"]  # fmt: skip
    proc = subprocess.Popen([*base, "trainer.max_epochs=100000"], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        deadline = time.time() + 240
        while not list(logs.glob("train/runs/*/checkpoints/last.ckpt")):  # a few epochs done
            assert proc.poll() is None and time.time() < deadline, proc.stdout.read()[-3000:]
            time.sleep(0.5)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        output = proc.communicate(timeout=120)[0]
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, output[-3000:]
    assert "Traceback" not in output
    (run,) = list(logs.glob("train/runs/*"))
    ckpt = run / "checkpoints" / "last.ckpt"
    assert f"saved {ckpt}" in output and f"ckpt_path={ckpt}" in output  # the resume command

    import torch

    saved = torch.load(ckpt, map_location="cpu", weights_only=False)
    step, epoch = saved["global_step"], saved["epoch"]
    assert step > 0
    target = epoch + 2
    res = subprocess.run([*base, f"trainer.max_epochs={target}", f"ckpt_path={ckpt}"], cwd=ROOT,
                         env=_env(), capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert [p.name for p in logs.glob("train/runs/*")] == [run.name]  # the same run directory
    assert len(list((run / "tensorboard").glob("events.out.tfevents.*"))) == 2  # one TB run
    assert "best_model_score" not in res.stderr + res.stdout
    resumed = torch.load(ckpt, map_location="cpu", weights_only=False)
    # 16 training shapes / batch 8 = 2 steps per epoch: every step exactly once.
    assert resumed["global_step"] == 2 * target and resumed["global_step"] > step
    assert resumed["epoch"] == target - 1


# -- one loader: apply and the explorer agree ---------------------------------------------------
PARITY = {  # file -> accepted?
    "sphere.obj": True, "cloud.npy": True, "cloud.xyz": True, "good.npy": True,
    "good.txt": True, "two.obj": True, "seam.obj": True, "far.npy": True,
    "sphere.weird": False, "adir": False, "empty.obj": False, "nan.obj": False,
    "nonmanifold.obj": False, "badidx.obj": False, "missing.obj": False, "desc.npy": False,
    "short.npy": False, "neg.npy": False, "bad.txt": False, "matrix.npy": False,
}  # fmt: skip


def test_apply_and_the_explorer_accept_and_refuse_the_same_files(fx, tmp_path, caplog):
    import logging

    from spec2shape.apps.drivers.common import Context
    from spec2shape.apps.outputs import Outputs
    from spec2shape.errors import Spec2ShapeError
    from spec2shape.explorer.session import ExplorerSession
    from spec2shape.runs import open_run

    run = open_run(fx["ckpt"])
    ctx = Context(run, run.data(), Outputs(tmp_path))  # what src/apply.py uses
    session = ExplorerSession.from_run(run)

    def outcome(load):
        caplog.clear()
        try:
            result = ("accepted", np.asarray(load()).round(10).tolist())
        except Spec2ShapeError as err:
            result = (type(err).__name__, str(err))
        warned = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
        return result, warned

    with caplog.at_level(logging.WARNING):
        for name, accepted in PARITY.items():
            path = str(fx["d"] / name)
            by_apply = outcome(lambda path=path: ctx.spectrum(path).evals)
            by_explorer = outcome(lambda path=path: session.load_file(path).evals)
            assert by_apply == by_explorer, name
            assert (by_apply[0][0] == "accepted") == accepted, (name, by_apply)
            if name in ("two.obj", "seam.obj", "far.npy"):  # dropped pieces / out of range
                assert by_apply[1], name
    # The seam is reported with its count and the weld before the piece is dropped.
    seam = outcome(lambda: ctx.spectrum(str(fx["d"] / "seam.obj")).evals)[1]
    assert any("vertices lie exactly on another vertex" in w and "--weld" in w for w in seam)


# -- the forking helper -------------------------------------------------------------------------
def _run_forked(script: str, argv: list[str], env: dict, stdout: Path, stderr: Path) -> int:
    """Run ``python <script> <argv>`` (with ``env`` added) in a forked child; its exit status."""
    pid = os.fork()
    if pid == 0:  # the child: become `python <script> <argv>`
        code = 1
        try:
            out = os.open(stdout, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            err = os.open(stderr, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(out, 1)
            os.dup2(err, 2)
            sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
            sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
            if script in HYDRA_SCRIPTS:
                _as_if_imported_after_logging_setup()
            os.environ.update(env)
            sys.argv = [script, *argv]
            sys.path[0] = str(Path(script).resolve().parent)
            import runpy

            runpy.run_path(script, run_name="__main__")
            code = 0
        except SystemExit as exc:  # what the interpreter does with it
            if exc.code is None or isinstance(exc.code, int):
                code = exc.code or 0
            else:
                print(exc.code, file=sys.stderr)
                code = 1
        except BaseException:
            import traceback

            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def _as_if_imported_after_logging_setup() -> None:
    """Undo what importing Lightning did because the root logger had no handler yet.

    A Hydra script imports Lightning inside its task function, after Hydra configured
    logging (root handlers present), so Lightning's loggers propagate to Hydra's handlers;
    in this helper Lightning was imported first and gave itself a stderr handler.
    """
    import logging

    for name in ("pytorch_lightning", "lightning_fabric"):
        logger = logging.getLogger(name)
        for handler in list(logger.handlers):
            logger.removeHandler(handler)
        logger.propagate = True


def _serve(spec: Path, out: Path) -> None:
    # Import the heavy modules once (the children inherit them), starting no threads.
    import hydra  # noqa: F401
    import pytorch_lightning  # noqa: F401
    import torch  # noqa: F401

    import spec2shape.apps.run  # noqa: F401
    import spec2shape.evaluate  # noqa: F401
    import spec2shape.explorer.run  # noqa: F401
    import spec2shape.training  # noqa: F401

    results = {}
    logs = out.parent / "case_logs"
    logs.mkdir(exist_ok=True)
    for cid, script, argv, env in json.loads(spec.read_text()):
        o, e = logs / f"{cid}.out", logs / f"{cid}.err"
        rc = _run_forked(script, argv, env, o, e)
        results[cid] = {"rc": rc, "stdout": o.read_text(errors="replace"),
                        "stderr": e.read_text(errors="replace")}  # fmt: skip
    out.write_text(json.dumps(results))


if __name__ == "__main__":
    _serve(Path(sys.argv[1]), Path(sys.argv[2]))
