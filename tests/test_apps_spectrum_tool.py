"""The spectrum tool against the sphere's analytic spectrum, and its files as app inputs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers.spectra import sphere_eigenvalues
from spec2shape.apps.spectrum_tool import main
from spec2shape.geometry.io import save_mesh
from spec2shape.runs.inputs import read_eigenvalues


def test_sphere_eigenvalues_written_as_npy_and_txt(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    save_mesh(tmp_path / "sphere.ply.gz", sphere.vertices, sphere.faces)
    paths = main([str(tmp_path / "sphere.ply.gz"), "--k", "15", "--out", str(tmp_path / "o")])
    assert [p.name for p in paths] == ["sphere.evals.npy", "sphere.evals.txt"]
    npy, txt = (read_eigenvalues(p, 15) for p in paths)
    np.testing.assert_array_equal(npy, txt)
    exact = sphere_eigenvalues(15)  # 2 (×3), 6 (×5), 12 (×7)
    np.testing.assert_allclose(npy, exact, rtol=2e-2)
    area = main(
        [
            str(tmp_path / "sphere.ply.gz"),
            "--k",
            "3",
            "--normalize",
            "area",
            "--format",
            "npy",
            "--out",
            str(tmp_path / "a"),
        ]
    )
    np.testing.assert_allclose(np.load(area[0]), 2.0 * 4 * np.pi, rtol=2e-2)


def test_eigenvalue_files_with_lambda0_or_too_few_values_are_refused(tmp_path):
    np.savetxt(tmp_path / "with0.txt", [0.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="starts with λ0 = 0"):
        read_eigenvalues(tmp_path / "with0.txt", 2)
    with pytest.raises(ValueError, match="holds 3 eigenvalues but the model needs k=30"):
        read_eigenvalues(tmp_path / "with0.txt", 30)


def test_old_out_dir_spelling_names_the_new_one(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["x.ply", "--out-dir", str(tmp_path)])
    assert exit_.value.code == 2
    assert f"--out-dir is spelled --out now: pass --out {tmp_path}" in capsys.readouterr().err
