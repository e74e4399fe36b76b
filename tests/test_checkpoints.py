"""open_run on a checkpoint: the model, its run config and its datamodule come back."""

from __future__ import annotations

import pytest
import torch

from spec2shape.runs import RunOverrides, open_run
from spec2shape.runs.checkpoints import read_checkpoint

K = 4  # helpers.runs.write_sphere_run


def test_model_and_data_come_back(run_dir):
    root, data, model = run_dir
    run = open_run(root / "checkpoints" / "last.ckpt")
    assert run.run_dir.root == root and run.epoch is not None
    assert run.k == K and run.mode == "mesh" and not run.model.training
    evals = torch.tensor([[2.0, 2.0, 2.0, 6.0]])
    with torch.no_grad():
        torch.testing.assert_close(
            run.model.shape_from_spectrum(evals), model.shape_from_spectrum(evals)
        )
    dm = run.datamodule("test")
    assert dm.k == K and dm.split_sizes["test"] == 2
    assert run.data_config().path == str(data)


def test_moved_checkpoint_needs_a_data_path(run_dir, tmp_path):
    root, data, _ = run_dir
    moved = tmp_path / "alone.ckpt"
    moved.write_bytes((root / "checkpoints" / "last.ckpt").read_bytes())
    run = open_run(moved)
    assert run.config is None and run.run_dir is None
    with pytest.raises(ValueError, match="no .hydra/config.yaml found next to .*alone.ckpt"):
        run.datamodule()
    run = open_run(moved, overrides=RunOverrides(data={"path": str(data)}))
    assert run.datamodule("test").split_sizes["train"] == 6


def test_missing_truncated_and_foreign_files_name_the_path(run_dir, tmp_path):
    root, _, _ = run_dir
    with pytest.raises(FileNotFoundError, match="nope.ckpt' does not exist"):
        read_checkpoint(tmp_path / "nope.ckpt")
    good = (root / "checkpoints" / "last.ckpt").read_bytes()
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match=r"cut.ckpt \(\d+ bytes\) is not a readable PyTorch"):
        read_checkpoint(cut)
    text = tmp_path / "notes.ckpt"
    text.write_text("hello")
    with pytest.raises(ValueError, match="notes.ckpt .*not a"):
        read_checkpoint(text)
    other = tmp_path / "tensor.ckpt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(ValueError, match="not a Lightning checkpoint .*'state_dict'"):
        read_checkpoint(other)
