"""Dataset files: invalid spectra, truncated files and interrupted first-use preparation
(issue 14). Spectra come from an analytic substitute (the round sphere's l(l+1)/r²) so the
bookkeeping is checked fast."""

import re
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

import spec2shape.data.spectra as spectra
from helpers.spectra import analytic_sphere_spectra, compute_spectra_cli, sphere_eigenvalues
from spec2shape.data import SpectralDataModule, compute_spectra, open_dataset, write_dataset

RADII = np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0])


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(spectra, "_spectrum", analytic_sphere_spectra)


def _dataset(path, K=6):
    m = trimesh.creation.icosphere(subdivisions=1)
    split = ["train", "train", "train", "train", "val", "test"]
    return write_dataset(
        path, vertices=m.vertices[None] * RADII[:, None, None], faces=m.faces, K=K, split=split
    )


def _spoil(path, rows_values):
    with h5py.File(path, "r+") as f:
        for row, values in rows_values.items():
            f["evals"][row] = values


@pytest.mark.parametrize(
    "bad, what",
    [
        ({1: [np.nan] * 6, 4: [np.inf] * 6}, r"NaN/inf in rows \[1, 4\]"),
        ({2: [-1.0, 2, 2, 2, 6, 6]}, r"negative in rows \[2\]"),
        ({3: [2.0, 2, 6, 2, 6, 6]}, r"unsorted in rows \[3\]"),
    ],
)
def test_reader_refuses_invalid_done_rows_and_the_command_fixes_them(tmp_path, fake, bad, what):
    path = _dataset(tmp_path / "d.h5")
    compute_spectra(path, progress=False)
    good = open_dataset(path).evals.copy()
    _spoil(path, bad)
    with open_dataset(path) as ds, pytest.raises(ValueError) as err:
        ds.evals_for(3)
    message = str(err.value)
    assert str(path) in message and "field 'evals'" in message
    assert re.search(what, message)
    command = message.split("`")[1].split()
    assert command[:2] == ["python", "data_prep/compute_spectra.py"]
    # The command it gives recomputes exactly those rows (plain compute_spectra would not).
    main = compute_spectra_cli()
    assert main([str(path), "--no-progress"]) == 0
    with open_dataset(path) as ds, pytest.raises(ValueError):
        ds.evals_for(3)
    assert main([*command[2:], "--no-progress"]) == 0
    with open_dataset(path) as ds:
        np.testing.assert_array_equal(ds.evals, good)


def test_recompute_invalid_touches_only_invalid_rows(tmp_path, fake, monkeypatch):
    path = _dataset(tmp_path / "d.h5")
    compute_spectra(path, progress=False)
    _spoil(path, {5: [np.nan] * 6})
    seen = []

    def recording(vertices, faces, k, order, normalize, boundary="neumann"):
        seen.append(float(np.linalg.norm(vertices, axis=1).mean()))
        return analytic_sphere_spectra(vertices, faces, k, order, normalize)

    monkeypatch.setattr(spectra, "_spectrum", recording)
    report = compute_spectra(path, progress=False, recompute_invalid=True)
    assert report.computed == 1 and report.skipped == 5
    np.testing.assert_allclose(seen, [RADII[5]], rtol=1e-3)


def test_truncated_file_names_path_and_fix(tmp_path, fake):
    path = _dataset(tmp_path / "d.h5")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"d\.h5 \(\d+ bytes\) cannot be read .*truncated.*"):
        open_dataset(path, prepare_hint="run `make-it`")
    with pytest.raises(ValueError, match="run `make-it`"):
        open_dataset(path, prepare_hint="run `make-it`")


def test_interrupted_first_use_preparation_is_resumed_by_the_datamodule(tmp_path, fake):
    path = tmp_path / "d.h5"
    calls = []

    def prepare(p):
        calls.append(p)
        if not Path(p).exists():
            _dataset(p)
        compute_spectra(p, progress=False)

    # First use interrupted after the file was written, before its spectra were done.
    _dataset(path)
    compute_spectra(path, progress=False)
    with h5py.File(path, "r+") as f:
        f["evals_done"][3:] = False
        f["evals"][3:] = np.nan
    dm = SpectralDataModule(path, k=4, batch_size=2, prepare=prepare)
    dm.prepare_data()
    assert calls == [path]
    dm.setup("fit")
    np.testing.assert_allclose(dm.train_evals()[3], sphere_eigenvalues(4, RADII[3]), rtol=1e-3)
    # A complete file is not prepared again.
    SpectralDataModule(path, k=4, prepare=prepare).prepare_data()
    assert calls == [path]


def test_datamodule_resumes_the_synthetic_default_preparation(tmp_path, fake):
    from functools import partial

    from spec2shape.sources.common import PrepOptions
    from spec2shape.sources.synthetic import prepare_synthetic

    options = PrepOptions(K=6, workers=1, progress=False)
    prepare = partial(prepare_synthetic, n_shapes=12, poses_per_style=3, options=options)
    path = tmp_path / "synthetic.h5"
    prepare(path)
    with h5py.File(path, "r+") as f:  # as if killed after the first chunk
        done = f["evals_done"][()]
        done[4:] = False
        f["evals_done"][...] = done
    with open_dataset(path) as ds, pytest.raises(ValueError, match="evals not computed"):
        ds.evals_for(4)
    dm = SpectralDataModule(path, k=4, prepare=prepare)
    dm.prepare_data()
    dm.setup("fit")
    with open_dataset(path) as ds:
        assert ds.spectra_complete
