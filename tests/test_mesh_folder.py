"""Folders of meshes in correspondence: discovery, labels, connectivity check, splits, CLI."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from spec2shape.data.store import open_dataset
from spec2shape.geometry.io import save_mesh
from spec2shape.sources import mesh_folder as mf
from spec2shape.sources.common import PrepOptions

ROOT = Path(__file__).resolve().parents[1]
SPHERE = trimesh.creation.icosphere(subdivisions=0)


def _faust_like(root, n_subjects=2, n_poses=10):
    """tr_reg_XYZ.ply with subject = index // 10, as FAUST numbers its registrations."""
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(n_subjects * n_poses):
        v = np.asarray(SPHERE.vertices) * (1 + 0.05 * rng.random(3))
        save_mesh(root / f"tr_reg_{i:03d}.ply", v, SPHERE.faces)


def test_labels_and_split_by_label(tmp_path):
    _faust_like(tmp_path / "reg")
    out = mf.prepare_mesh_folder(
        tmp_path / "reg",
        tmp_path / "f.h5",
        labels={"subject": r"tr_reg_\d(\d)\d"},
        split_label="subject",
        test_values=["1"],
        fractions=(0.7, 0.3, 0.0),
        options=PrepOptions(K=4, progress=False),
    )
    with open_dataset(out) as ds:
        subj = ds.labels["subject"]
        np.testing.assert_array_equal(subj, ["0"] * 10 + ["1"] * 10)
        np.testing.assert_array_equal(ds.split_indices("test"), np.arange(10, 20))
        assert len(ds.split_indices("val")) == 3 and len(ds.split_indices("train")) == 7
        assert ds.labels["file"][7] == "tr_reg_007.ply"
        mesh = trimesh.load(tmp_path / "reg" / "tr_reg_007.ply", process=False)
        np.testing.assert_allclose(ds.vertices(7), mesh.vertices, rtol=1e-6)
        np.testing.assert_array_equal(ds.faces(), SPHERE.faces)
        assert np.isfinite(ds.evals).all()


def test_mismatching_connectivity_names_the_file(tmp_path):
    _faust_like(tmp_path, n_subjects=1, n_poses=4)
    flipped = np.asarray(SPHERE.faces)[:, [0, 2, 1]]
    save_mesh(tmp_path / "tr_reg_002.ply", SPHERE.vertices, flipped)
    paths = mf.find_mesh_files(tmp_path)
    with pytest.raises(ValueError, match=r"tr_reg_002\.ply: connectivity differs.*face 0"):
        mf.load_shared_connectivity(paths, progress=False)
    big = trimesh.creation.icosphere(subdivisions=1)
    save_mesh(tmp_path / "tr_reg_001.ply", big.vertices, big.faces)
    with pytest.raises(ValueError, match=r"tr_reg_001\.ply: 42 vertices"):
        mf.load_shared_connectivity(paths, progress=False)


def test_label_regex_errors(tmp_path):
    _faust_like(tmp_path, n_subjects=1, n_poses=2)
    paths = mf.find_mesh_files(tmp_path)
    with pytest.raises(ValueError, match="does not match file 'tr_reg_000.ply'"):
        mf.parse_labels(paths, tmp_path, {"pose": r"pose_(\d+)"})
    with pytest.raises(ValueError, match="invalid regular expression"):
        mf.parse_labels(paths, tmp_path, {"pose": r"("})
    assert mf.parse_labels(paths, tmp_path, {"id": r"\d+"})["id"].tolist() == ["000", "001"]


def test_split_by_label_rules():
    values = np.array(list("aabbccdd"))
    split = mf.split_by_label(values, ["d"], val_values=["c"])
    assert split.tolist() == ["train"] * 4 + ["val"] * 2 + ["test"] * 2
    with pytest.raises(ValueError, match=r"\['z'\].*occur in no file"):
        mf.split_by_label(values, ["z"])
    with pytest.raises(ValueError, match="no training shapes"):
        mf.split_by_label(values, ["a", "b", "c", "d"])


def test_missing_folder_names_layout(tmp_path):
    with pytest.raises(FileNotFoundError, match="identical faces"):
        mf.find_mesh_files(tmp_path / "none")
    with pytest.raises(FileNotFoundError, match=r"no files match '\*\.obj'.*--pattern"):
        mf.find_mesh_files(tmp_path, "*.obj")


def _load_cli(script):
    spec = importlib.util.spec_from_file_location(f"cli_{script[:-3]}", ROOT / "data_prep" / script)
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    return cli


def test_cli_random_split_is_seeded(tmp_path):
    _faust_like(tmp_path / "reg")
    cli = _load_cli("mesh_folder.py")
    splits = []
    for name in ("a.h5", "b.h5"):
        rc = cli.main(
            [
                str(tmp_path / "reg"),
                "--out",
                str(tmp_path / name),
                "--seed",
                "4",
                "--split",
                "0.5,0.25,0.25",
                "--no-spectra",
                "--no-progress",
                "--length-unit",
                "cm",
                "--label",
                "subject=tr_reg_\\d(\\d)\\d",
            ]
        )
        assert rc == 0
        with open_dataset(tmp_path / name) as ds:
            splits.append([ds.split_indices(s).tolist() for s in ("train", "val", "test")])
            assert ds.length_unit == "cm"
    assert splits[0] == splits[1] and [len(s) for s in splits[0]] == [10, 5, 5]
    nowhere = [str(tmp_path / "nowhere"), "--out", str(tmp_path / "c.h5"), "--length-unit", "m"]
    with pytest.raises(SystemExit) as stop:  # a user error: message, exit status 2
        cli.main(nowhere)
    assert stop.value.code == 2


@pytest.mark.parametrize(
    "script, words",
    [
        ("mesh_folder.py", ["faust.is.tue.mpg.de", "identical faces"]),
        ("coma.py", ["coma.is.tue.mpg.de", "<subject>/<expression>"]),
        ("smal.py", ["smal.is.tue.mpg.de"]),
        ("shapenet_wt.py", ["shapenet.org", "<synset>"]),
    ],
)
def test_every_cli_help_says_where_data_comes_from(script, words, capsys):
    with pytest.raises(SystemExit) as exit_info:
        _load_cli(script).main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for w in words:
        assert w in text


def test_cli_runs_as_a_script():
    res = subprocess.run(
        [sys.executable, str(ROOT / "data_prep" / "mesh_folder.py"), "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "NAME=REGEX" in res.stdout
