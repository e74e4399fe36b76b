"""compute_spectra: values, resumability, failures, settings guard, workers, CLI.

Most tests substitute the FEM solver by the analytic spectrum of a round sphere,
l(l+1)/r² with multiplicity 2l+1 and r measured from the mesh, so that they check the
bookkeeping (rows, chunks, flags, variants) fast; ``test_real_fem_*`` runs the cubic FEM.
"""

import h5py
import numpy as np
import pytest
import trimesh

import spec2shape.data.spectra as spectra
from helpers.spectra import analytic_sphere_spectra, compute_spectra_cli, sphere_eigenvalues
from spec2shape.data import SpectraFailedError, compute_spectra, open_dataset, write_dataset

RADII = np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])


def _make(path, K=6, variants=True):
    m = trimesh.creation.icosphere(subdivisions=1)
    verts = m.vertices[None] * RADII[:, None, None]
    small = trimesh.creation.icosphere(subdivisions=0)
    var = {
        "coarse": {
            "vertices": [small.vertices * 2.0, small.vertices * 5.0],
            "faces": [small.faces, small.faces],
            "source_index": [3, 6],
        }
    }
    return write_dataset(
        path, vertices=verts, faces=m.faces, K=K, variants=var if variants else None
    )


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(spectra, "_spectrum", analytic_sphere_spectra)


def _evals(path):
    with h5py.File(path) as f:
        return f["evals"][()], f["variants/coarse/evals"][()]


def test_fills_main_and_variants(tmp_path, fake):
    path = _make(tmp_path / "d.h5")
    report = compute_spectra(path, k=6, chunk_size=3, progress=False)
    assert (report.computed, report.skipped, report.n_failed) == (9, 0, 0)
    with open_dataset(path) as ds:
        np.testing.assert_allclose(ds.evals, [sphere_eigenvalues(6, r) for r in RADII], rtol=1e-6)
        v = ds.variant("coarse")
        np.testing.assert_allclose(
            v.evals, [sphere_eigenvalues(6, 2.0), sphere_eigenvalues(6, 5.0)], rtol=1e-6
        )
        assert ds.evals_attrs["order"] == 3 and ds.evals_attrs["normalize"] == "none"
    again = compute_spectra(path, progress=False)  # nothing left to do
    assert (again.computed, again.skipped) == (0, 9)


class Killed(BaseException):
    """Stands for SIGKILL/KeyboardInterrupt: not a per-shape failure."""


def test_resume_after_interruption_matches_clean_run(tmp_path, fake, monkeypatch):
    clean = _make(tmp_path / "clean.h5")
    compute_spectra(clean, chunk_size=3, progress=False)

    path = _make(tmp_path / "killed.h5")
    calls = []

    def dies_in_second_chunk(vertices, faces, k, order, normalize, boundary="neumann"):
        calls.append(1)
        if len(calls) == 5:
            raise Killed
        return analytic_sphere_spectra(vertices, faces, k, order, normalize)

    monkeypatch.setattr(spectra, "_spectrum", dies_in_second_chunk)
    with pytest.raises(Killed):
        compute_spectra(path, chunk_size=3, progress=False)
    with h5py.File(path) as f:  # exactly the first chunk is on disk
        np.testing.assert_array_equal(f["evals_done"][()], [1, 1, 1, 0, 0, 0, 0])
        assert np.isnan(f["evals"][3:]).all()
    monkeypatch.setattr(spectra, "_spectrum", analytic_sphere_spectra)
    report = compute_spectra(path, chunk_size=3, progress=False)
    assert (report.computed, report.skipped) == (6, 3)
    for a, b in zip(_evals(path), _evals(clean), strict=True):
        np.testing.assert_array_equal(a, b)


def test_failures_recorded_and_raised(tmp_path, fake, monkeypatch):
    path = _make(tmp_path / "d.h5")

    def fails_on_radius_2(vertices, faces, k, order, normalize, boundary="neumann"):
        if abs(np.linalg.norm(vertices, axis=1).mean() - 2.0) < 1e-3:
            raise ValueError("mesh has 2 connected components")
        return analytic_sphere_spectra(vertices, faces, k, order, normalize)

    monkeypatch.setattr(spectra, "_spectrum", fails_on_radius_2)
    with pytest.raises(SpectraFailedError, match=r"2 spectra failed.*--allow-failures") as info:
        compute_spectra(path, progress=False)
    # Row 3 of the main shapes and variant row 0 (radius 2) failed; everything else is written.
    assert info.value.report.failures == {
        "/": {3: "ValueError: mesh has 2 connected components"},
        "variants/coarse": {0: "ValueError: mesh has 2 connected components"},
    }
    assert spectra.stored_failures(path) == info.value.report.failures
    with open_dataset(path) as ds:
        np.testing.assert_array_equal(ds.evals_done, [1, 1, 1, 0, 1, 1, 1])
        assert ds.failures == {3: "ValueError: mesh has 2 connected components"}
        with h5py.File(path) as f:
            assert np.isnan(f["evals"][3]).all() and np.isfinite(f["evals"][4]).all()
    report = compute_spectra(path, progress=False, allow_failures=True)  # retries only those
    assert (report.computed, report.skipped, report.n_failed) == (0, 7, 2)
    monkeypatch.setattr(spectra, "_spectrum", analytic_sphere_spectra)
    report = compute_spectra(path, progress=False)
    assert (report.computed, report.n_failed) == (2, 0)
    assert spectra.stored_failures(path) == {}


def test_refuses_to_mix_settings(tmp_path, fake):
    path = _make(tmp_path / "d.h5", K=6)
    compute_spectra(path, progress=False)
    with pytest.raises(ValueError, match=r"order=3.*requested K=6, order=1.*--overwrite-evals"):
        compute_spectra(path, order=1, progress=False)
    with pytest.raises(ValueError, match=r"K=6.*requested K=9.*--overwrite-evals"):
        compute_spectra(path, k=9, progress=False)
    compute_spectra(path, k=9, order=1, overwrite_evals=True, progress=False)
    with open_dataset(path) as ds:
        assert ds.K == 9 and ds.evals_attrs["order"] == 1
        np.testing.assert_allclose(ds.evals_for(9)[1], sphere_eigenvalues(9, 1.0), rtol=1e-6)
        assert ds.variant("coarse").evals.shape == (2, 9)


def test_workers_match_serial(tmp_path, fake):
    serial, parallel = _make(tmp_path / "s.h5"), _make(tmp_path / "p.h5")
    compute_spectra(serial, chunk_size=2, progress=False)
    report = compute_spectra(parallel, workers=2, chunk_size=2, progress=False)
    assert report.computed == 9
    for a, b in zip(_evals(serial), _evals(parallel), strict=True):
        np.testing.assert_array_equal(a, b)


def test_cli_exit_codes(tmp_path, fake, monkeypatch):
    main = compute_spectra_cli()
    path = _make(tmp_path / "d.h5", variants=False)

    def always_fails(vertices, faces, k, order, normalize, boundary="neumann"):
        raise RuntimeError("ARPACK did not converge")

    monkeypatch.setattr(spectra, "_spectrum", always_fails)
    assert main([str(path), "--no-progress"]) == 1
    assert main([str(path), "--no-progress", "--allow-failures"]) == 0
    monkeypatch.setattr(spectra, "_spectrum", analytic_sphere_spectra)
    assert main([str(path), "--no-progress"]) == 0
    assert main([str(path), "--no-progress", "--k", "4"]) == 1  # would mix K=6 and K=4
    assert main([str(path), "--no-progress", "--k", "4", "--overwrite-evals"]) == 0
    with open_dataset(path) as ds:
        np.testing.assert_allclose(ds.evals_for(4)[0], sphere_eigenvalues(4, RADII[0]), rtol=1e-6)
    assert main([str(tmp_path / "missing.h5"), "--no-progress"]) == 1


def test_real_fem_scaled_icospheres(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=3)  # 642 vertices
    radii = np.array([1.0, 2.0, 0.5])
    paths = [
        write_dataset(
            tmp_path / f"s{w}.h5",
            vertices=m.vertices[None] * radii[:, None, None],
            faces=m.faces,
            K=15,
        )
        for w in (1, 2)
    ]
    for workers, path in zip((1, 2), paths, strict=True):
        compute_spectra(path, order=3, workers=workers, chunk_size=2, progress=False)
    with open_dataset(paths[0]) as ds, open_dataset(paths[1]) as ds2:
        evals = ds.evals
        np.testing.assert_array_equal(ds2.evals, evals)  # deterministic Lanczos start vector
    expected = np.array([sphere_eigenvalues(15, r) for r in radii])
    # Flat triangles cap the accuracy at O(h²): ~1% at 642 vertices for l <= 3.
    np.testing.assert_allclose(evals, expected, rtol=2e-2)
    np.testing.assert_allclose(evals[1] * 4.0, evals[0], rtol=1e-5)  # λ(2X) = λ(X) / 4


def _hold_open(path, seconds):
    """A second process that keeps ``path`` open for reading (and so HDF5-locked)."""
    import subprocess
    import sys

    code = (
        "import sys, time, h5py\n"
        "f = h5py.File(sys.argv[1], 'r'); print('open', flush=True)\n"
        "time.sleep(float(sys.argv[2])); f.close()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(path), str(seconds)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "open"
    return proc


def test_a_reader_in_another_process_is_waited_for_then_named(tmp_path, fake, monkeypatch):
    path = _make(tmp_path / "d.h5", variants=False)
    # Released within the wait: the run simply completes.
    holder = _hold_open(path, 1.0)
    monkeypatch.setattr(spectra, "LOCK_WAIT_S", 20.0)
    compute_spectra(path, k=6, workers=1, progress=False)
    holder.wait(timeout=30)
    with h5py.File(path) as f:
        assert f["evals_done"][()].all() and np.isfinite(f["evals"][()]).all()
    # Held longer than the wait: an error naming the file and the way to resume.
    path2 = _make(tmp_path / "e.h5", variants=False)
    holder = _hold_open(path2, 30.0)
    monkeypatch.setattr(spectra, "LOCK_WAIT_S", 0.5)
    try:
        with pytest.raises(BlockingIOError, match=r"e\.h5 is open in another process.*rerun"):
            compute_spectra(path2, k=6, workers=1, progress=False)
    finally:
        holder.kill()
        holder.wait()
