"""The options every ``prepare_*`` function shares: one validated value, one CLI mapping."""

from __future__ import annotations

import argparse
import inspect

import pytest

from spec2shape.errors import ConfigError
from spec2shape.sources.cli import add_prep_arguments, prep_options
from spec2shape.sources.coma import import_coma_mat, prepare_coma
from spec2shape.sources.common import DEFAULT_OPTIONS, PrepOptions, build_or_resume
from spec2shape.sources.ict_facekit import prepare_ict_face
from spec2shape.sources.mesh_folder import prepare_mesh_folder
from spec2shape.sources.shapenet_wt import prepare_shapenet_wt
from spec2shape.sources.smal import prepare_smal
from spec2shape.sources.synthetic import prepare_synthetic, prepare_synthetic2d

PREPARE = (
    prepare_synthetic,
    prepare_synthetic2d,
    prepare_smal,
    prepare_mesh_folder,
    prepare_coma,
    import_coma_mat,
    prepare_shapenet_wt,
    prepare_ict_face,
)
SHARED = ("K", "order", "workers", "seed", "overwrite", "spectra", "progress")


@pytest.mark.parametrize("prepare", PREPARE, ids=lambda f: f.__name__)
def test_every_prepare_function_takes_one_options_value(prepare):
    params = inspect.signature(prepare).parameters
    assert not set(SHARED) & set(params), "the shared options belong in PrepOptions"
    assert isinstance(params["options"].default, PrepOptions)


def test_defaults_are_the_documented_ones():
    assert DEFAULT_OPTIONS == PrepOptions(K=60, order=3, workers=1, seed=0)
    synthetic = inspect.signature(prepare_synthetic).parameters["options"].default
    assert (synthetic.K, synthetic.order, synthetic.workers) == (30, 3, 2)  # = model.k
    assert inspect.signature(import_coma_mat).parameters["options"].default.K is None


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"K": 0}, "K=0 is out of range"),
        ({"K": "abc"}, "K='abc'"),
        ({"order": 4}, "order=4: the FEM degree must be one of (1, 2, 3)"),
        ({"workers": 0}, "workers=0 is out of range"),
        ({"seed": -1}, "seed=-1 is out of range"),
        ({"overwrite": "maybe"}, "overwrite='maybe': expected a boolean"),
        ({"progress": 1}, "progress=1: expected a boolean"),
    ],
)
def test_bad_options_are_refused_by_name(bad, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        PrepOptions(**bad)


def test_command_line_values_become_ints():
    assert PrepOptions(K="30", workers=2.0, seed="7") == PrepOptions(K=30, workers=2, seed=7)


def test_require_K_names_the_source():
    with pytest.raises(ConfigError, match="prepare_smal: PrepOptions.K=None"):
        PrepOptions(K=None).require_K("prepare_smal")


def test_cli_flags_map_onto_the_options():
    parser = argparse.ArgumentParser()
    add_prep_arguments(parser)
    argv = "--k 12 --order 2 --workers 3 --seed 5 --overwrite --no-spectra --no-progress"
    assert prep_options(parser.parse_args(argv.split())) == PrepOptions(
        K=12, order=2, workers=3, seed=5, overwrite=True, spectra=False, progress=False
    )
    assert prep_options(parser.parse_args([])) == DEFAULT_OPTIONS
    bare = argparse.ArgumentParser()  # a script without --no-spectra computes them
    add_prep_arguments(bare, spectra=False)
    assert prep_options(bare.parse_args([])).spectra is True


def test_build_or_resume_follows_overwrite_and_spectra(tmp_path):
    out = tmp_path / "x.h5"
    built = []

    def build():
        built.append(1)
        out.write_bytes(b"")

    quiet = PrepOptions(spectra=False, progress=False)
    build_or_resume(out, build, quiet)
    build_or_resume(out, build, quiet)  # kept: resumed, not rebuilt
    assert len(built) == 1
    build_or_resume(out, build, PrepOptions(overwrite=True, spectra=False))
    assert len(built) == 2
