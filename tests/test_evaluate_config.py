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
from spec2shape.evaluate import evaluate
from spec2shape.runs import RunOverrides, open_run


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


def _restored(overrides):
    """The data config eval restores for ``overrides`` (ckpt_path first)."""
    cfg = _eval_cfg(overrides)
    run = open_run(cfg.ckpt_path, overrides=RunOverrides.collect(cfg, overrides))
    return run, run.data_config(rebuild_missing=True)


def test_restored_data_config_takes_command_line_data_values(run_dir):
    root, data, _ = run_dir
    ckpt = root / "checkpoints" / "last.ckpt"
    overrides = [f"ckpt_path={ckpt}", "data.batch_size=3", "data.num_workers=0"]
    run, restored = _restored(overrides)
    # The run's dataset (not conf/data/synthetic.yaml's), the checkpoint's k, and the value
    # typed on the command line on top of the run's batch_size=2.
    assert restored.path == str(data) and restored.k == run.k == 4
    assert restored.batch_size == 3
    # The same collector serves the applications and the explorer (conf/apply.yaml's
    # data section holds only path): the same restored config from the same command line.
    line = [f"ckpt_path={ckpt}", f"data.path={data}", "+data.batch_size=3", "+data.num_workers=0"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        apply_cfg = compose("apply", overrides=line)
    collected = RunOverrides.collect(apply_cfg, line)
    assert collected.data == {"path": str(data), "batch_size": 3, "num_workers": 0}
    assert OmegaConf.to_container(restored) == OmegaConf.to_container(
        open_run(ckpt, overrides=collected).data_config(rebuild_missing=True)
    )


def test_a_data_k_override_other_than_the_models_is_refused(run_dir):
    root, _, _ = run_dir
    overrides = [f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", "data.k=7"]
    with pytest.raises(ConfigError, match="data.k=7 but .* maps k=4"):
        _restored(overrides)


def test_a_chosen_data_group_is_kept(run_dir):
    root, _, _ = run_dir
    overrides = [f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", "data=synthetic2d"]
    cfg = _eval_cfg(overrides)
    collected = RunOverrides.collect(cfg, overrides)
    assert collected.data_group
    from spec2shape.evaluate import _data_section

    run = open_run(cfg.ckpt_path, overrides=collected)
    run.data_section = _data_section(cfg, collected, True)
    assert run.data_config().path.endswith("synthetic2d.h5") and run.data_config().k == run.k


def test_restored_seed_is_the_training_runs(run_dir):
    """``data.seed: ${seed}`` resolves against the training run's seed, not eval's."""
    root, _, _ = run_dir
    trained = open_run(root / "checkpoints" / "last.ckpt")
    trained.config = OmegaConf.merge(trained.config, {"seed": 7, "data": {"seed": "${seed}"}})
    assert trained.data_config().seed == 7


def test_a_paths_override_relocates_the_restored_data(run_dir, tmp_path):
    root, _, _ = run_dir
    overrides = [f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", f"paths.data_dir={tmp_path}"]
    _, restored = _restored(overrides)
    assert restored.path == str(tmp_path / "spheres.h5")


def test_eval_script_refuses_a_model_override(run_dir, tmp_path):
    root, _, _ = run_dir
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "src" / "eval.py"),
         f"ckpt_path={root / 'checkpoints' / 'last.ckpt'}", "model.alpha=1",
         f"hydra.run.dir={tmp_path}"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    assert (
        "eval.py uses the checkpoint's model; model.alpha cannot be changed at evaluation"
        in proc.stderr.strip().splitlines()[0]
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
    moved = tmp_path / "elsewhere.h5"
    moved.write_bytes(data.read_bytes())
    run = open_run(
        root / "checkpoints" / "last.ckpt", overrides=RunOverrides(data={"path": str(moved)})
    )
    assert run.data().path == moved
