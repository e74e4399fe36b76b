"""What eval.py restores from a trained run and what it refuses (spec2shape.evaluate)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from helpers.datasets import CONF, ROOT
from spec2shape.errors import ConfigError
from spec2shape.evaluate import _restore_data, evaluate, parse_overrides
from spec2shape.runs.checkpoints import load_trained


def _eval_cfg(overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("eval", overrides=overrides)


@pytest.mark.parametrize("override", ["model.alpha=1", "+model.extra=2", "model.k=60"])
def test_model_overrides_are_refused_with_the_fix(run_dir, override):
    root, _, _ = run_dir
    overrides = [f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", override]
    key = override.lstrip("+").split("=")[0]
    with pytest.raises(ConfigError, match=f"uses the checkpoint's model; {key} cannot be changed"):
        evaluate(_eval_cfg(overrides), overrides)


def test_restored_data_config_takes_command_line_data_values(run_dir):
    root, data, _ = run_dir
    trained = load_trained(root / "checkpoints" / "last.ckpt")
    overrides = [f"ckpt_path={trained.ckpt_path}", "data.batch_size=3", "data.num_workers=0"]
    cfg = _eval_cfg(overrides)
    _restore_data(cfg, trained, parse_overrides(overrides))
    # The run's dataset (not conf/data/synthetic.yaml's), the checkpoint's k, and the value
    # typed on the command line on top of the run's batch_size=2.
    assert cfg.data.path == str(data) and cfg.data.k == trained.k == 4
    assert cfg.data.batch_size == 3
    # The same restorer serves the applications and the explorer.
    assert OmegaConf.to_container(cfg.data) == OmegaConf.to_container(
        trained.data_config(rebuild_missing=True, batch_size=3, num_workers=0)
    )


def test_a_chosen_data_group_is_kept(run_dir):
    root, _, _ = run_dir
    trained = load_trained(root / "checkpoints" / "last.ckpt")
    overrides = [f"ckpt_path={trained.ckpt_path}", "data=synthetic2d"]
    cfg = _eval_cfg(overrides)
    _restore_data(cfg, trained, parse_overrides(overrides))
    assert cfg.data.path.endswith("synthetic2d.h5")


def test_restored_seed_is_the_training_runs(run_dir):
    """``data.seed: ${seed}`` resolves against the training run's seed, not eval's."""
    root, _, _ = run_dir
    trained = load_trained(root / "checkpoints" / "last.ckpt")
    trained.run_config = OmegaConf.merge(
        trained.run_config, {"seed": 7, "data": {"seed": "${seed}"}}
    )
    assert trained.data_config().seed == 7


def test_a_paths_override_relocates_the_restored_data(run_dir, tmp_path):
    root, _, _ = run_dir
    trained = load_trained(root / "checkpoints" / "last.ckpt")
    overrides = [f"ckpt_path={trained.ckpt_path}", f"paths.data_dir={tmp_path}"]
    cfg = _eval_cfg(overrides)
    _restore_data(cfg, trained, parse_overrides(overrides))
    assert cfg.data.path == str(tmp_path / "spheres.h5")


def test_eval_script_refuses_a_model_override(run_dir, tmp_path):
    root, _, _ = run_dir
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "src" / "eval.py"),
         f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", "model.alpha=1",
         f"hydra.run.dir={tmp_path}"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode != 0
    assert (
        "eval.py uses the checkpoint's model; model.alpha cannot be changed at evaluation"
        in proc.stdout + proc.stderr
    )


def test_apply_names_the_new_spelling_of_a_moved_dataset(tmp_path):
    from spec2shape.apps.run import apply

    cfg = OmegaConf.create(
        {"ckpt_path": "run/last.ckpt", "data_path": "moved.h5", "app": {"name": "editing"}}
    )
    with pytest.raises(ConfigError, match="data_path=moved.h5 is spelled data.path= now"):
        apply(cfg, tmp_path)


def test_apply_reads_a_moved_dataset_from_data_path(run_dir, tmp_path):
    root, data, _ = run_dir
    from spec2shape.runs.inputs import RunData

    trained = load_trained(root / "checkpoints" / "last.ckpt")
    moved = tmp_path / "elsewhere.h5"
    moved.write_bytes(data.read_bytes())
    assert RunData.of_run(trained, path=str(moved)).path == moved
