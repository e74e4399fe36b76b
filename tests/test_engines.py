"""compute_spectra on a Dask distributed cluster against the local process engine.

The cluster is a real one on the loopback interface: a scheduler and two single-threaded
worker processes, started and stopped by the module fixture; the workers import the package
and run the cubic FEM themselves (no substituted solver can reach them), so the comparison
with the process engine is on real spectra, bit for bit.
"""

import importlib.util
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

import spec2shape.data.spectra as spectra
from spec2shape.data import compute_spectra, write_dataset
from spec2shape.data.engines import DaskEngine
from spec2shape.data.spectra import stored_failures

distributed = pytest.importorskip("distributed")

K = 8
BAD_ROW = 3  # all vertices at one point: every face degenerate, mesh_spectrum raises


def _shapes(n=7):
    """Anisotropically scaled, jittered icospheres (162 vertices) in correspondence."""
    m = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(1)
    base = m.vertices + 0.02 * rng.standard_normal(m.vertices.shape)
    scales = rng.uniform(0.6, 1.6, (n, 1, 3))
    verts = base[None] * scales
    verts[BAD_ROW] = 0.0
    return verts, np.asarray(m.faces)


def _write(path):
    verts, faces = _shapes()
    small = trimesh.creation.icosphere(subdivisions=1)
    variants = {
        "coarse": {
            "vertices": [small.vertices * 2.0, small.vertices * [1.0, 1.5, 0.7]],
            "faces": [small.faces, small.faces],
            "source_index": [0, 5],
        }
    }
    return write_dataset(path, vertices=verts, faces=faces, K=K, variants=variants)


def _evals(path):
    with h5py.File(path) as f:
        return (
            f["evals"][()],
            f["evals_done"][()],
            f["variants/coarse/evals"][()],
            f["variants/coarse/evals_done"][()],
        )


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cl:
        yield cl


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same file prepared by the process engine (one process)."""
    path = _write(tmp_path_factory.mktemp("ref") / "ref.h5")
    report = compute_spectra(path, chunk_size=3, allow_failures=True, progress=False)
    assert report.failures == {"/": {BAD_ROW: report.failures["/"][BAD_ROW]}}
    return path


@pytest.mark.slow
def test_dask_matches_process_engine_bitwise(tmp_path, cluster, reference):
    path = _write(tmp_path / "d.h5")
    report = compute_spectra(
        path,
        engine="dask",
        scheduler=cluster.scheduler_address,
        chunk_size=3,
        allow_failures=True,
        progress=False,
    )
    assert report.computed == 7 - 1 + 2 and report.skipped == 0
    for a, b in zip(_evals(reference), _evals(path), strict=True):
        np.testing.assert_array_equal(a, b)
    # The failure is recorded per shape, with the reason from the worker.
    assert set(report.failures) == {"/"} and list(report.failures["/"]) == [BAD_ROW]
    assert "degenerate" in report.failures["/"][BAD_ROW]
    assert stored_failures(path) == stored_failures(reference)
    evals = _evals(path)[0]
    good = np.delete(evals, BAD_ROW, axis=0)
    assert np.isfinite(good).all() and (np.diff(good, axis=1) >= 0).all() and (good > 0).all()


@pytest.mark.slow
def test_killed_driver_resumes_on_dask(tmp_path, cluster, reference, monkeypatch):
    path = _write(tmp_path / "d.h5")
    real_write = spectra._write_chunk
    written = []

    def killed_after_first_chunk(*args):
        if written:
            raise KeyboardInterrupt  # the driver dies between two chunks
        written.append(1)
        real_write(*args)

    monkeypatch.setattr(spectra, "_write_chunk", killed_after_first_chunk)
    with pytest.raises(KeyboardInterrupt):
        compute_spectra(path, engine="dask", scheduler=cluster.scheduler_address,
                        chunk_size=3, allow_failures=True, progress=False)  # fmt: skip
    monkeypatch.setattr(spectra, "_write_chunk", real_write)
    assert _evals(path)[1].sum() == 3  # the first chunk only
    report = compute_spectra(path, engine="dask", scheduler=cluster.scheduler_address,
                             chunk_size=3, allow_failures=True, progress=False)  # fmt: skip
    assert report.skipped == 3 and report.computed == 7 - 3 - 1 + 2
    for a, b in zip(_evals(reference), _evals(path), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_cli_engine_dask(tmp_path, cluster, reference):
    script = Path(__file__).resolve().parents[1] / "data_prep" / "compute_spectra.py"
    spec = importlib.util.spec_from_file_location("compute_spectra_cli", script)
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    path = _write(tmp_path / "d.h5")
    args = [str(path), "--no-progress", "--engine", "dask"]
    args += ["--scheduler", cluster.scheduler_address]
    assert cli.main(args) == 1  # the degenerate shape fails
    assert cli.main([*args, "--allow-failures"]) == 0
    for a, b in zip(_evals(reference), _evals(path), strict=True):
        np.testing.assert_array_equal(a, b)


def test_engine_errors(tmp_path):
    path = _write(tmp_path / "d.h5")
    with pytest.raises(ValueError, match="engine must be one of"):
        compute_spectra(path, engine="spark", progress=False)
    with pytest.raises(ValueError, match="needs engine='dask'"):
        compute_spectra(path, scheduler="tcp://127.0.0.1:1", progress=False)
    with pytest.raises(
        ConnectionError, match=r"no scheduler with workers at 'tcp://127\.0\.0\.1:9'"
    ):
        DaskEngine(scheduler="tcp://127.0.0.1:9", timeout=1.0)
