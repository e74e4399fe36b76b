"""Every config composes; every data × model combination and experiment runs fast_dev_run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf, open_dict

from helpers.datasets import CONF, ROOT, compose_train, tiny_cfg
from helpers.folds import fold_file
from spec2shape.models.components import MeshEncoder, PointNetEncoder
from spec2shape.training import train

DATA = sorted(p.stem for p in (Path(CONF) / "data").glob("*.yaml"))
MODELS = ["mesh_mlp", "pointnet"]
EXPERIMENTS = sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml"))
PAPER_EXPERIMENTS = ["coma_mesh", "coma_pointnet", "smal_mesh", "smal_pointnet",
                     "shapenet_pointnet"]  # fmt: skip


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


@pytest.mark.parametrize("k", [15, 60])
@pytest.mark.parametrize("experiment", [None, *EXPERIMENTS])
def test_k_sweep_means_the_same_with_and_without_an_experiment(experiment, k):
    """The rule (docs/architecture.md, "Configs"): model.k is the one key of the number of
    eigenvalues; data.k follows it, and so does the latent size unless model.latent_dim is
    set. `-m model.k=15,60` is these two compositions."""
    base = [] if experiment is None else [f"experiment={experiment}"]
    cfg = compose_train(*base, f"model.k={k}")
    assert cfg.model.k == cfg.data.k == k
    assert cfg.model.latent_dim == k
    assert cfg.model.pi.in_features == cfg.model.rho.out_features == k
    assert cfg.model.pi.out_features == cfg.model.rho.in_features == k
    pinned = compose_train(*base, f"model.k={k}", "model.latent_dim=12")
    assert pinned.model.latent_dim == pinned.model.pi.out_features == 12 and pinned.data.k == k


def test_no_data_config_or_experiment_pins_k_seed_or_latent():
    for group in ("data", "experiment"):
        for path in sorted((Path(CONF) / group).glob("*.yaml")):
            cfg = OmegaConf.load(path)
            data = cfg.get("data") if group == "experiment" else cfg
            model = cfg.get("model") or {}
            assert "k" not in (data or {}) and "seed" not in (data or {}), path
            assert "k" not in model and "latent_dim" not in model, path


@pytest.mark.parametrize("experiment", [None, "ict_mesh"])
def test_data_seed_is_the_run_seed_unless_set(experiment):
    base = [] if experiment is None else [f"experiment={experiment}"]
    cfg = compose_train(*base)
    assert cfg.data.seed == cfg.seed == (42 if experiment is None else 1234)
    assert compose_train(*base, "seed=7").data.seed == 7
    own = compose_train(*base, "seed=7", "data.seed=3")
    assert own.data.seed == 3 and own.seed == 7


def test_optuna_search_composes_over_alpha_and_lr():
    cfg = compose_train("hparams_search=optuna", hydra_cfg=True)
    assert cfg.optimized_metric == "val/sfs_error"
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_.endswith("OptunaSweeper") and sweeper.direction == "minimize"
    assert set(sweeper.params) == {"model.alpha", "model.optimizer.lr"}
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"


@pytest.mark.slow
def test_optuna_search_runs_two_trials(tiny, tmp_path):
    """Two fast_dev_run trials of src/train.py hparams_search=optuna on the tiny dataset."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "src" / "train.py"), "hparams_search=optuna",
         "debug=fast_dev_run", f"data.path={tiny}", "model.k=4", "data.batch_size=8",
         "trainer.accelerator=cpu", "hydra.sweeper.n_trials=2",
         "hydra.sweeper.sampler.n_startup_trials=2", f"paths.log_dir={tmp_path}"],
        capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = next(tmp_path.rglob("optimization_results.yaml"))
    best = OmegaConf.load(results)
    assert set(best.best_params) == {"model.alpha", "model.optimizer.lr"}
    assert 1e-6 <= best.best_params["model.alpha"] <= 1e-2 and best.best_value >= 0


def test_optimized_metric_must_be_logged():
    from spec2shape.errors import ConfigError
    from spec2shape.training import optimized_metric

    cfg = OmegaConf.create({"optimized_metric": "val/nope"})
    with pytest.raises(ConfigError, match="val/nope was not logged by this run"):
        optimized_metric(cfg, {"val/sfs_error": 1.0})
    assert optimized_metric(OmegaConf.create({"optimized_metric": None}), {}) is None
    assert optimized_metric(OmegaConf.create({"optimized_metric": "a"}), {"a": 2}) == 2.0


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


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("data", DATA)
def test_data_model_fast_dev_run(data, model, tiny, tmp_path):
    # data=ict_coma_folds reads a fold (data.fold: 0): a file that stores folds.
    path = fold_file(tmp_path / "folds.h5")[0] if data == "ict_coma_folds" else tiny
    cfg = tiny_cfg(path, tmp_path, f"data={data}", f"model={model}")
    _fast_dev_run(cfg)


@pytest.mark.slow
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_experiment_fast_dev_run(experiment, tiny, tmp_path):
    cfg = tiny_cfg(tiny, tmp_path, f"experiment={experiment}")
    assert cfg.model.k == 4  # tiny_cfg's k=4 override wins over the experiment's 30
    _fast_dev_run(cfg)


@pytest.mark.parametrize("preset", ["mesh_mlp_authors", "pointnet_authors"])
def test_authors_preset_fast_dev_run(preset, tiny, tmp_path):  # noqa: F811
    over = ["data.mode=points", "data.n_points=0.5"] if preset.startswith("pointnet") else []
    _fast_dev_run(tiny_cfg(tiny, tmp_path, f"model={preset}", *over))
