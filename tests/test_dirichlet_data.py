"""Dirichlet spectra through the data pipeline: compute_spectra, the file attribute, training."""

import h5py
import numpy as np
import pytest

from spec2shape.data import write_dataset
from spec2shape.data.datamodules import SpectralDataModule
from spec2shape.data.spectra import compute_spectra
from spec2shape.data.store import open_dataset
from test_mesh_spectrum import grid

SCALES = np.array([1.0, 2.0, 1.0, 1.5])


def square_dirichlet(k, s):
    """π²(m² + n²)/s² of the s × s square, m, n ≥ 1."""
    m = np.arange(1, 10)
    return np.pi**2 * np.sort((m[:, None] ** 2 + m[None, :] ** 2).ravel())[:k] / s**2


@pytest.fixture
def squares(tmp_path):
    v, f = grid(7, 7)
    v3 = np.c_[v, np.zeros(len(v))]
    return write_dataset(
        tmp_path / "squares.h5",
        vertices=v3[None] * SCALES[:, None, None],
        faces=f,
        K=4,
        split=["train", "train", "val", "test"],
    )


def test_dirichlet_spectra_are_computed_stored_and_checked_by_training(squares):
    compute_spectra(squares, k=4, order=3, boundary="dirichlet", progress=False)
    with open_dataset(squares) as ds:
        assert ds.evals_attrs["boundary"] == "dirichlet"
        want = np.array([square_dirichlet(4, s) for s in SCALES])
        np.testing.assert_allclose(ds.evals, want, rtol=2e-4)
    with pytest.raises(ValueError, match=r"boundary='dirichlet'.*requested.*boundary='neumann'"):
        compute_spectra(squares, k=4, order=3, boundary="neumann", progress=False)

    with pytest.raises(ValueError, match=r"holds dirichlet spectra.*data.boundary='neumann'"):
        SpectralDataModule(squares, k=4).setup()
    dm = SpectralDataModule(squares, k=4, boundary="dirichlet")
    dm.setup()
    assert dm.train_evals().shape == (2, 4)

    # Old files have no attribute: they hold Neumann spectra.
    with h5py.File(squares, "r+") as f:
        del f["evals"].attrs["boundary"]
    SpectralDataModule(squares, k=4).setup()
    with pytest.raises(ValueError, match="holds neumann spectra"):
        SpectralDataModule(squares, k=4, boundary="dirichlet").setup()


def test_bad_boundary_names_the_argument(squares):
    with pytest.raises(ValueError, match="compute_spectra: boundary must be one of"):
        compute_spectra(squares, boundary="Dirichlet", progress=False)
    with pytest.raises(ValueError, match="SpectralDataModule: boundary must be one of"):
        SpectralDataModule(squares, k=4, boundary="clamped")
