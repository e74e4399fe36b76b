"""Every config composes; every data × model combination and experiment runs fast_dev_run."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf, open_dict

from spec2shape.models.components import MeshEncoder, PointNetEncoder
from spec2shape.training import train
from test_training import CONF, tiny, tiny_cfg  # noqa: F401  (fixture re-export)

DATA = sorted(p.stem for p in (Path(CONF) / "data").glob("*.yaml"))
MODELS = ["mesh_mlp", "pointnet"]
EXPERIMENTS = sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml"))
PAPER_EXPERIMENTS = ["coma_mesh", "coma_pointnet", "smal_mesh", "smal_pointnet",
                     "shapenet_pointnet"]  # fmt: skip


def compose_train(*overrides: str, hydra_cfg: bool = False):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=hydra_cfg)


def test_config_inventory():
    assert {"synthetic", "ict_face"} <= set(DATA)
    assert set(PAPER_EXPERIMENTS + ["ict_mesh", "ict_pointnet", "synthetic_mesh"]) <= set(
        EXPERIMENTS
    )


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("data", DATA)
def test_data_model_combination_composes(data, model, tmp_path):
    cfg = compose_train(f"data={data}", f"model={model}", f"paths.output_dir={tmp_path}")
    assert cfg.data._target_ == "spec2shape.data.datamodules.SpectralDataModule"
    assert cfg.data.k == cfg.model.k == 30 and cfg.model.latent_dim == 30
    # With the data-derived sizes filled in, the model instantiates with consistent parts.
    with open_dict(cfg):
        cfg.model.n_vertices, cfg.model.dim = 50, 3
    net = instantiate(cfg.model)
    assert isinstance(net.encoder, PointNetEncoder if model == "pointnet" else MeshEncoder)
    assert net.hparams.recon == ("chamfer" if model == "pointnet" else "mse")
    assert OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves


def test_k_sweep_value_reaches_data_and_latent():
    cfg = compose_train("model.k=15")
    assert cfg.data.k == 15 and cfg.model.latent_dim == 15 and cfg.model.pi.in_features == 15
    cfg = compose_train("model.k=60", "model.latent_dim=30")
    assert cfg.model.rho.out_features == 60 and cfg.model.rho.in_features == 30


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_experiment_composes_with_paper_hyperparameters(experiment):
    cfg = compose_train(f"experiment={experiment}")
    assert cfg.task_name == experiment
    assert cfg.model.optimizer.lr == 1e-4 and cfg.data.batch_size == 16
    assert cfg.model.k == 30 and cfg.model.latent_dim == 30
    if experiment.startswith("ict_coma"):
        # α rescaled to COMA's balance of the terms (n and λ scale; conf/experiment/ict_coma_mesh)
        assert 0 < cfg.model.alpha < 1e-4
    else:
        assert cfg.model.alpha == 1e-4
    assert cfg.trainer.max_epochs >= 1
    pointnet = experiment.endswith("pointnet")
    assert cfg.model.recon == ("chamfer" if pointnet else "mse")
    assert cfg.data.mode == ("points" if pointnet else "mesh")


@pytest.mark.parametrize(
    "overrides, check",
    [
        (["trainer=cpu"], lambda c: c.trainer.accelerator == "cpu"),
        (["trainer=gpu"], lambda c: c.trainer.accelerator == "gpu"),
        (["trainer=ddp"], lambda c: c.trainer.strategy == "ddp" and c.trainer.sync_batchnorm),
        (["logger=csv"], lambda c: list(c.logger) == ["csv"]),
        (["logger=many_loggers"], lambda c: set(c.logger) == {"csv", "tensorboard"}),
        (["callbacks=none"], lambda c: not c.callbacks),
        (["callbacks=[default,early_stopping]"],
         lambda c: {"model_checkpoint", "early_stopping", "mesh_logger"} <= set(c.callbacks)),
        (["debug=default"], lambda c: c.trainer.max_epochs == 1 and c.logger is None),
        (["debug=fast_dev_run"], lambda c: c.trainer.fast_dev_run is True),
        (["debug=overfit"], lambda c: c.trainer.overfit_batches == 2),
        (["model.use_rho=false"], lambda c: c.model.use_rho is False),
    ],
)  # fmt: skip
def test_group_options_compose(overrides, check):
    assert check(compose_train(*overrides))


@pytest.mark.parametrize("launcher, target", [("joblib", "JoblibLauncher"),
                                              ("slurm", "SlurmLauncher")])  # fmt: skip
def test_launchers_compose(launcher, target):
    cfg = compose_train(f"hydra/launcher={launcher}", hydra_cfg=True)
    assert cfg.hydra.launcher._target_.endswith(target)


def test_multirun_jobs_get_their_own_directories():
    cfg = compose_train(hydra_cfg=True)
    sweep = OmegaConf.to_container(cfg.hydra.sweep)  # unresolved: job fields are set per job
    assert sweep["subdir"] == "${hydra.job.num}"
    assert sweep["dir"].startswith("${paths.log_dir}/${task_name}/multiruns/")
    assert cfg.paths.log_dir.endswith("outputs")


def _fast_dev_run(cfg):
    with open_dict(cfg):
        cfg.trainer.fast_dev_run = True
    metrics = train(cfg)
    assert "test/sfs_error" in metrics
    return metrics


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("data", DATA)
def test_data_model_fast_dev_run(data, model, tiny, tmp_path):  # noqa: F811
    cfg = tiny_cfg(tiny, tmp_path, f"data={data}", f"model={model}")
    _fast_dev_run(cfg)


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_experiment_fast_dev_run(experiment, tiny, tmp_path):  # noqa: F811
    cfg = tiny_cfg(tiny, tmp_path, f"experiment={experiment}")
    assert cfg.model.k == 4  # tiny_cfg's k=4 override wins over the experiment's 30
    _fast_dev_run(cfg)


@pytest.mark.parametrize("preset", ["mesh_mlp_authors", "pointnet_authors"])
def test_authors_preset_fast_dev_run(preset, tiny, tmp_path):  # noqa: F811
    over = ["data.mode=points", "data.n_points=0.5"] if preset.startswith("pointnet") else []
    _fast_dev_run(tiny_cfg(tiny, tmp_path, f"model={preset}", *over))
