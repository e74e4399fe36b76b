"""The trained run as one object (spec2shape.runs.run): every entry opens it the same way.

* eval, apply, explore and export all open their run through ``open_run`` and see the same
  k, spectrum settings and shapes;
* a user mesh's spectrum, as apply and the explorer compute it, equals the dataset's own
  stored spectrum of the same mesh to 1e-10 — with non-default settings (P2, unit area), so a
  call site that restated the default (P3, unnormalised) would be caught;
* the one run-directory rule (``RunDir.of``) and the spectrum settings value object.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from omegaconf import OmegaConf

from helpers.models import tiny_model
from helpers.runs import save_run
from spec2shape.config import resume_dir
from spec2shape.data.spectra import compute_spectra
from spec2shape.data.store import open_dataset, write_dataset
from spec2shape.errors import ConfigError, InputError
from spec2shape.geometry.io import save_mesh
from spec2shape.run_dir import RunDir
from spec2shape.runs import RunOverrides, open_run
from spec2shape.spectral import mesh_spectrum
from spec2shape.spectral.settings import SpectrumSettings

K = 5
SETTINGS = SpectrumSettings(order=2, normalize="area")  # not the defaults, on purpose


@pytest.fixture(scope="module")
def p2_run(tmp_path_factory):
    """A run over 8 ellipsoids whose spectra were computed by compute_spectra with P2 and
    area normalisation: ``(checkpoint, dataset, run root)``."""
    root = tmp_path_factory.mktemp("p2run")
    ico = trimesh.creation.icosphere(subdivisions=1)
    scale = np.stack([np.linspace(0.8, 1.2, 8), np.ones(8), np.linspace(1.3, 0.9, 8)], 1)
    data = write_dataset(
        root / "ellipsoids.h5",
        vertices=scale[:, None, :] * ico.vertices[None],
        faces=ico.faces,
        K=K,
        split=["train"] * 6 + ["test"] * 2,
    )
    compute_spectra(data, order=2, normalize="area", workers=1, progress=False)
    torch.manual_seed(0)
    model = tiny_model(n=len(ico.vertices), k=K, latent=3)
    ckpt = save_run(root, model, "ellipsoids.h5", K, batch_size=2)
    return ckpt, data, root


def test_settings_travel_with_the_dataset(p2_run):
    ckpt, data, _ = p2_run
    with open_dataset(data) as ds:
        assert SpectrumSettings.from_attrs(ds.evals_attrs) == SETTINGS
    run = open_run(ckpt)
    assert run.settings == SETTINGS == run.data().settings


def test_a_user_mesh_spectrum_equals_the_datasets_own(p2_run, tmp_path):
    from spec2shape.apps.drivers.common import Context
    from spec2shape.apps.outputs import Outputs
    from spec2shape.explorer.session import ExplorerSession

    ckpt, data, _ = p2_run
    run = open_run(ckpt)
    row = int(run.data().rows("test")[1])
    vertices, faces = run.data().vertices[row], run.data().faces
    mesh = tmp_path / "user.ply"
    save_mesh(mesh, vertices, faces)
    stored = run.data().evals[row]
    via_apply = Context(run, run.data(), Outputs(tmp_path / "out")).spectrum(str(mesh)).evals
    via_explorer = ExplorerSession.from_run(run).load_file(mesh).evals
    via_run = run.spectrum(vertices, faces)
    for got in (via_apply, via_explorer, via_run):
        np.testing.assert_allclose(got, stored, rtol=1e-10, atol=0)
    # The project's defaults would not have matched: the settings are really used.
    default = mesh_spectrum(vertices, faces, k=K)
    assert np.abs(default / stored - 1).max() > 1e-3


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _explore(tmp_path) -> list[str]:
    return [f"explore.port={_free_port()}", f"explore.out={tmp_path / 'saved'}"]


def _spy(monkeypatch, module) -> list:
    """Record every Run that ``module``'s ``open_run`` returns."""
    opened = []
    real = module.open_run

    def spy(*args, **kwargs):
        run = real(*args, **kwargs)
        opened.append(run)
        return run

    monkeypatch.setattr(module, "open_run", spy)
    return opened


def _seen(run) -> tuple:
    dm = run.datamodule("test")
    return run.k, run.settings, dm.n_vertices, dm.split_sizes["test"], str(dm.path)


def test_eval_apply_explore_and_export_open_the_same_run(p2_run, tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    import spec2shape.apps.run as apps_run
    import spec2shape.evaluate as evaluate
    import spec2shape.explorer.run as explorer_run
    import spec2shape.runs.export as export
    from helpers.datasets import CONF

    ckpt, data, _ = p2_run
    opened = {}
    line = [f"ckpt_path={ckpt}", "callbacks=none", "logger=csv", "trainer.accelerator=cpu",
            "trainer.enable_progress_bar=false", f"paths.output_dir={tmp_path}/eval"]  # fmt: skip
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("eval", overrides=line)
    opened["eval"] = _spy(monkeypatch, evaluate)
    evaluate.evaluate(cfg, line)

    opened["apply"] = _spy(monkeypatch, apps_run)
    app = OmegaConf.create(
        {"ckpt_path": str(ckpt), "app": {"name": "shape_from_spectrum", "input": "test:0"}}
    )
    apps_run.apply(app, tmp_path / "apply", overrides=[])

    opened["explore"] = _spy(monkeypatch, explorer_run)
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        ex = compose("explore", overrides=[f"ckpt_path={ckpt}", *_explore(tmp_path)])
    explorer_run.build_app(ex, overrides=[]).stop()

    opened["export"] = _spy(monkeypatch, export)
    export.write_example_inputs(ckpt, "ellipsoids", tmp_path / "examples")

    seen = {entry: [_seen(run) for run in runs] for entry, runs in opened.items()}
    assert all(len(runs) == 1 for runs in seen.values()), seen
    first = seen["eval"][0]
    assert first == (K, SETTINGS, 42, 2, str(data))
    assert all(runs[0] == first for runs in seen.values()), seen


def test_a_shipped_model_opens_the_same_way_in_apply_and_explore(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    import spec2shape.apps.run as apps_run
    import spec2shape.explorer.run as explorer_run
    from helpers.datasets import CONF

    opened = {"apply": _spy(monkeypatch, apps_run)}
    app = OmegaConf.create(
        {"pretrained": "synthetic", "app": {"name": "shape_from_spectrum", "input": "test:0"}}
    )
    apps_run.apply(app, tmp_path / "apply", overrides=[])
    opened["explore"] = _spy(monkeypatch, explorer_run)
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        ex = compose("explore", overrides=["pretrained=synthetic", *_explore(tmp_path)])
    explorer_run.build_app(ex, overrides=[]).stop()
    (a,), (e,) = opened["apply"], opened["explore"]
    assert a.name == e.name == "synthetic" and a.ckpt_path == e.ckpt_path
    assert _seen(a) == _seen(e)
    assert a.data().path.name == "examples.h5"


def test_both_or_neither_model_source_is_one_config_error(p2_run):
    ckpt, _, _ = p2_run
    with pytest.raises(ConfigError, match="both name a model; pass one of them"):
        open_run(ckpt, "synthetic")
    with pytest.raises(ConfigError, match="ckpt_path is required"):
        open_run()


def test_the_collector_reads_the_command_line_and_ignores_null_defaults():
    cfg = OmegaConf.create({"data": {"path": None}, "paths": {"data_dir": "/d"}})
    got = RunOverrides.collect(cfg, ["paths.data_dir=/d", "data.path=null", "model.alpha=2"])
    assert got.data == {} and got.paths == {"data_dir": "/d"} and not got.data_group
    assert got.model == ("model.alpha=2",)
    # Without a command line, a data section that is not a data config of its own.
    assert RunOverrides.collect(OmegaConf.create({"data": {"path": "x.h5"}})).data == {
        "path": "x.h5"
    }
    assert RunOverrides.collect(OmegaConf.create({"data": {"_target_": "m", "path": "x"}})) == (
        RunOverrides()
    )


# -- the run-directory rule and the settings value -------------------------------------------
def test_run_dir_is_the_nearest_directory_with_a_hydra_config(tmp_path):
    run = tmp_path / "outputs" / "train" / "runs" / "t"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text("{}")
    (run / "checkpoints").mkdir()
    ckpt = run / "checkpoints" / "last.ckpt"
    ckpt.write_bytes(b"")
    deep = run / "evaluation" / "tables"
    deep.mkdir(parents=True)
    assert RunDir.of(ckpt).root == run and RunDir.of(ckpt).last_checkpoint == ckpt
    assert RunDir.of(deep / "shape_from_spectrum.csv").root == run
    assert RunDir.of(tmp_path / "alone.ckpt") is None
    # Training's resume uses the same rule, and only for a run's own checkpoints/.
    assert resume_dir(str(ckpt), "fresh") == str(run)
    stray = run / "stray.ckpt"
    stray.write_bytes(b"")
    assert resume_dir(str(stray), "fresh") == "fresh"
    assert resume_dir(str(tmp_path / "alone.ckpt"), "fresh") == "fresh"


def test_settings_round_trip_defaults_and_refusals():
    s = SpectrumSettings(order=1, normalize="area", boundary="dirichlet")
    assert SpectrumSettings.from_attrs(s.to_attrs()) == s
    # Files that predate an attribute, and the writer's "not recorded" orders 0 / -1.
    assert SpectrumSettings.from_attrs({}) == SpectrumSettings() == SpectrumSettings(3, "none")
    assert SpectrumSettings.from_attrs({"order": -1, "normalize": b"area"}).normalize == "area"
    with pytest.raises(InputError, match="f.h5: .*FEM order must be one of"):
        SpectrumSettings.from_attrs({"order": 4}, source="f.h5")
    with pytest.raises(InputError, match="normalisation"):
        SpectrumSettings(normalize="volume")
