"""train.py's resume path and its log (issue 14): a bad ``ckpt_path`` fails before any work
with the file named, and Lightning's cloud-service tip is not printed."""

from __future__ import annotations

import logging

import pytest

from helpers.datasets import tiny_cfg
from spec2shape.training import train


@pytest.mark.parametrize(
    "content, error, match",
    [
        (None, FileNotFoundError, r"missing\.ckpt'? does not exist"),
        (
            b"not a checkpoint at all",
            ValueError,
            r"bad\.ckpt is not a PyTorch checkpoint.*ckpt_path=<run dir>",
        ),
    ],
)
def test_resume_from_a_bad_checkpoint_names_the_file(tiny, tmp_path, content, error, match):
    ckpt = tmp_path / ("missing.ckpt" if content is None else "bad.ckpt")
    if content is not None:
        ckpt.write_bytes(content)
    cfg = tiny_cfg(tiny, tmp_path / "run", "test=false", f"ckpt_path={ckpt}")
    with pytest.raises(error, match=match):
        train(cfg)
    assert not (tmp_path / "run" / "checkpoints").exists()  # failed before training started


def test_no_cloud_logging_tip(tiny, tmp_path, caplog):
    caplog.set_level(logging.INFO)
    train(tiny_cfg(tiny, tmp_path, "trainer.max_epochs=1", "test=false", "callbacks=none"))
    assert "GPU available" in caplog.text  # Lightning's other rank-zero messages still show
    assert "pypi.org/project/litlogger" not in caplog.text and "Tip:" not in caplog.text
