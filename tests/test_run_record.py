"""The run record: a training run appends its provenance and Table-1 numbers to a results
CSV; the results tables are generated from those records; the tables committed in the docs
are what the script prints."""

from __future__ import annotations

import csv
import re
import statistics
import subprocess
import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from helpers.datasets import CONF, ROOT
from helpers.folds import fold_file
from spec2shape.errors import InputError
from spec2shape.evaluation.callbacks.record import (
    RECORD_FIELDS,
    append_records,
    pca_floor,
    read_records,
)
from spec2shape.evaluation.tables import read_results_csv
from spec2shape.training import train

sys.path.insert(0, str(ROOT / "docs" / "results" / "ict_coma"))
import tables  # noqa: E402  (docs/results/ict_coma/tables.py)


def _run(data, out, record, *extra):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("train", overrides=[
            "experiment=ict_coma_mesh", "data=ict_coma_folds", f"data.path={data}",
            f"paths.output_dir={out}", "model.k=4", "data.batch_size=8", "trainer.max_epochs=2",
            "trainer.accelerator=cpu", "trainer.enable_progress_bar=false",
            "trainer.enable_model_summary=false", "logger=csv",
            "callbacks=[default,evaluation,record]", "~callbacks.spectrum_estimation_curves",
            "~callbacks.distribution_shift", f"callbacks.record.path={record}",
            "callbacks.record.overrides=['experiment=ict_coma_mesh','data=ict_coma_folds']",
            *extra,
        ])  # fmt: skip
    train(cfg)
    return out


def test_runs_append_records_that_match_their_own_results(tmp_path):
    data, fac = fold_file(tmp_path / "folds.h5")
    record = tmp_path / "runs.csv"
    a = _run(data, tmp_path / "a", record, "data.fold=2", "seed=1")
    b = _run(data, tmp_path / "b", record, "data.fold=5", "seed=1")
    lines = read_records(record)
    with open(record) as f:
        assert sum(1 for line in f if line.startswith("run_id,")) == 1  # one header
    by_run = {}
    for line in lines:
        by_run.setdefault(line["run_id"], []).append(line)
    assert len(by_run) == 2
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                            text=True, check=True).stdout.strip()  # fmt: skip
    for run_dir, fold in ((a, 2), (b, 5)):
        (mine,) = [v for v in by_run.values() if v[0]["fold"] == str(fold)]
        head = mine[0]
        assert head["commit"] == commit and head["seed"] == "1" and head["epochs"] == "2"
        assert int(head["test_identity"]) == 6 - fold == fac["fold_test"][fold]
        assert int(head["val_identity"]) == fac["fold_val"][fold]
        assert float(head["wall_s"]) > 0 and head["overrides"]
        # Every Table-1 number equals the run's own results file (metres → ×1e-5 m²).
        cols, res = read_results_csv(run_dir / "evaluation" / "shape_from_spectrum.csv")
        got = {(r["metric"], r["resolution"]): float(r["value"]) for r in mine}
        n = 0
        for method, by_col in res.items():
            for col in cols:
                if not np.isnan(by_col[col]):
                    assert got[method, col] == pytest.approx(by_col[col] / 1e-5, rel=1e-12)
                    n += 1
        assert n >= 8 and ("model", "res12") in got  # the fold's re-meshed column too
        assert got["pca_floor", "full"] > 0
        # The run directory keeps its own copy of the record.
        assert len(read_records(run_dir / "record.csv")) == len(mine)
    # The generated tables: the model row is the mean ± std of the two runs' values.
    text = tables.tables([record])
    model = [
        float(r["value"]) for r in lines if r["metric"] == "model" and r["resolution"] == "full"
    ]
    want = f"{statistics.fmean(model):.2f} ± {statistics.stdev(model):.2f}"
    row = next(line for line in text.splitlines() if line.startswith("| Ours D(π(λ))"))
    assert row.split(" | ")[2] == want
    assert "2 (test id 4)" in text and "5 (test id 1)" in text


def test_append_is_atomic_and_checks_the_header(tmp_path):
    path = tmp_path / "runs.csv"
    row = dict.fromkeys(RECORD_FIELDS, "")
    row.update(run_id="r1", metric="model", resolution="full", value="1.5", unit="1e-5 m2")
    append_records(path, [row, {**row, "resolution": "res200"}])
    append_records(path, [{**row, "run_id": "r2"}])
    assert [r["run_id"] for r in read_records(path)] == ["r1", "r1", "r2"]
    other = tmp_path / "other.csv"
    other.write_text("name,value\nx,1\n")
    with pytest.raises(InputError, match="header"):
        append_records(other, [row])
    assert other.read_text() == "name,value\nx,1\n"  # refused, untouched
    with pytest.raises(InputError, match="RECORD_FIELDS"):
        append_records(path, [{**row, "colour": "red"}])
    assert len(read_records(path)) == 3


def test_pca_floor_by_hand():
    # Training shapes on one line through the centre: rank 1 reconstructs any point on it
    # exactly and leaves the orthogonal offset.
    train_x = np.array([[[0.0, 0.0, 0.0]], [[2.0, 0.0, 0.0]]])
    test_x = np.array([[[3.0, 4.0, 0.0]]])
    assert pca_floor(train_x, test_x, 1) == pytest.approx(16.0)
    assert pca_floor(train_x, test_x, 0) == pytest.approx(4.0 + 16.0)


def test_committed_tables_are_what_the_script_prints():
    """Every generated block in docs/results equals tables.py's output on its sources."""
    docs = sorted((ROOT / "docs" / "results").rglob("*.md"))
    checked = 0
    for doc in docs:
        text = doc.read_text()
        for m in re.finditer(r"<!-- tables\.py: begin \(generated from (.*?);", text):
            sources = [doc.parent / s.strip() for s in m.group(1).split(",")]
            committed = tables.committed_block(text[m.start() :])
            assert committed == tables.block(sources, relative_to=doc.parent), (
                f"{doc}: the generated tables differ from `python docs/results/ict_coma/"
                f"tables.py --update {doc.relative_to(ROOT)} ...`; regenerate them"
            )
            checked += 1
    assert checked >= 1
    # The committed record CSV is a record CSV (header checked).
    with open(ROOT / "docs" / "results" / "ict_coma" / "runs.csv", newline="") as f:
        assert tuple(next(csv.reader(f))) == RECORD_FIELDS


def test_dirty_ignores_the_record_file_only(tmp_path):
    import subprocess

    from spec2shape.evaluation.callbacks.record import git_state

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "runs.csv").write_text("header\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    assert git_state(tmp_path, ignore=tmp_path / "runs.csv")[1] is False
    (tmp_path / "runs.csv").write_text("header\nrow\n")  # an earlier run's record
    assert git_state(tmp_path)[1] is True
    assert git_state(tmp_path, ignore=tmp_path / "runs.csv")[1] is False
    (tmp_path / "code.py").write_text("x = 2\n")  # the code itself changed
    assert git_state(tmp_path, ignore=tmp_path / "runs.csv")[1] is True
    assert git_state(tmp_path, ignore="/elsewhere/runs.csv")[1] is True
