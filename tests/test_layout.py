"""The renamed raw-source package: the old import paths keep working for one release."""

import importlib
import subprocess
import sys

import pytest

SUBMODULES = [
    "cli",
    "coma",
    "common",
    "ict_facekit",
    "mesh_folder",
    "shapenet_wt",
    "smal",
    "synthetic",
]


@pytest.mark.parametrize("name", SUBMODULES)
def test_old_path_is_the_new_module_with_a_warning(name):
    sys.modules.pop(f"spec2shape.datasets.{name}", None)
    with pytest.warns(DeprecationWarning, match=f"spec2shape.sources.{name}"):
        old = importlib.import_module(f"spec2shape.datasets.{name}")
    assert old is importlib.import_module(f"spec2shape.sources.{name}")


def test_from_import_warns_and_gives_the_same_object():
    code = (
        "import warnings; warnings.simplefilter('error', DeprecationWarning)\n"
        "try:\n"
        "    from spec2shape.datasets.synthetic import prepare_synthetic\n"
        "except DeprecationWarning as w:\n"
        "    print('warned', w)\n"
        "from spec2shape.sources.synthetic import prepare_synthetic as new\n"
        "warnings.simplefilter('ignore')\n"
        "from spec2shape.datasets.synthetic import prepare_synthetic\n"
        "assert prepare_synthetic is new\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "warned spec2shape.datasets.synthetic is deprecated" in out.stdout


def test_attribute_access_on_the_old_package():
    import spec2shape.datasets as old

    sys.modules.pop("spec2shape.datasets.smal", None)
    old.__dict__.pop("smal", None)
    with pytest.warns(DeprecationWarning):
        assert old.smal is importlib.import_module("spec2shape.sources.smal")
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        old.nope  # noqa: B018


def test_files_written_under_the_old_generator_name_are_reused(tmp_path):
    import numpy as np

    from spec2shape.data.store import write_dataset
    from spec2shape.sources.synthetic import matches_existing

    path = tmp_path / "old.h5"
    tri = np.array([[0, 1, 2]])
    write_dataset(
        path,
        vertices=np.eye(3, dtype=np.float32)[None],
        faces=tri,
        split=["train"],
        K=1,
        attrs={
            "generator": "spec2shape.datasets.synthetic.prepare_synthetic",
            "parameters": {"a": 1},
        },
    )
    assert matches_existing(path, "spec2shape.sources.synthetic.prepare_synthetic", {"a": 1})
    with pytest.raises(ValueError, match="different parameters"):
        matches_existing(path, "spec2shape.sources.synthetic.prepare_synthetic", {"a": 2})
