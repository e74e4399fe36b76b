"""Cross-run report: Table 1 / Table 2 merge on fixture results written here."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spec2shape.evaluation import paper
from spec2shape.evaluation.report import load_run, table1, table2, write_report
from spec2shape.evaluation.tables import (
    choose_scale,
    format_markdown_table,
    read_results_csv,
    write_table,
)

COLUMNS = ["full", "res1000", "res500", "res200"]


def _run(
    root: Path,
    name: str,
    k: int,
    use_rho: bool,
    base: float,
    *,
    json_meta=True,
    seed=0,
    epochs=100,
    dataset=None,
    length_unit=...,
) -> Path:
    """A fake run directory: model errors base·(1, 2, 3, 4), NN errors 10× larger."""
    out = root / name / "evaluation"
    out.mkdir(parents=True)
    model = {c: base * (j + 1) for j, c in enumerate(COLUMNS)}
    write_table(
        out / "shape_from_spectrum.csv",
        COLUMNS,
        {"model": model, "nn_spectrum": {c: 10 * v for c, v in model.items()}},
    )
    meta = {"k": k, "use_rho": use_rho, "dataset": str(dataset or "")}
    if length_unit is not ...:  # results written since the JSON records it
        meta["length_unit"] = length_unit
    if json_meta:
        (out / "shape_from_spectrum.json").write_text(json.dumps(meta))
    hydra = root / name / ".hydra"
    hydra.mkdir()
    model = f"model:\n  k: {k}\n  use_rho: {str(use_rho).lower()}\n" if not json_meta else ""
    (hydra / "config.yaml").write_text(f"seed: {seed}\n{model}trainer:\n  max_epochs: {epochs}\n")
    return root / name


@pytest.fixture
def runs(tmp_path):
    return {
        "ours30": _run(tmp_path / "multirun", "0", 30, True, 1e-5),
        "ours15": _run(tmp_path / "multirun", "1", 15, True, 2e-5, json_meta=False),
        "ours60": _run(tmp_path / "multirun", "2", 60, True, 3e-5),
        "norho30": _run(tmp_path, "norho", 30, False, 5e-5),
    }


def test_csv_round_trip_keeps_full_precision(tmp_path):
    rows = {"model": {"full": 1.2345678901234567e-05, "res500": math.pi}, "nn": {"full": 2.0}}
    write_table(tmp_path / "t.csv", ["full", "res500"], rows)
    columns, back = read_results_csv(tmp_path / "t.csv")
    assert columns == ["full", "res500"]
    assert back["model"] == rows["model"]
    assert math.isnan(back["nn"]["res500"])


def test_load_run_reads_json_or_hydra_config(runs):
    r30 = load_run(runs["ours30"])
    assert (r30.k, r30.use_rho) == (30, True)
    assert r30.rows["model"]["res500"] == pytest.approx(3e-5)
    r15 = load_run(runs["ours15"])  # no JSON: falls back to .hydra/config.yaml
    assert (r15.k, r15.use_rho) == (15, True)
    assert load_run(runs["norho30"]).use_rho is False


def test_table1_rows_and_paper_numbers(runs):
    results = [load_run(p) for p in runs.values()]
    columns, rows = table1(results, k=30)
    assert columns == COLUMNS
    assert rows["Ours (n=1)"]["full"][0] == pytest.approx(1e-5)
    assert math.isnan(rows["Ours (n=1)"]["full"][1])  # one seed: no std
    assert rows["Ours without ρ (n=1)"]["res200"][0] == pytest.approx(2e-4)
    assert rows["NN (n=1)"]["res1000"][0] == pytest.approx(2e-4)  # NN row of the with-ρ runs
    # The paper's Table 1, aligned by vertex count ("1000" → res1000, full → full).
    assert rows["Ours without ρ [paper, COMA]"] == {
        "full": 1.89e-05,
        "res1000": 1.82e-05,
        "res500": 2.06e-05,
        "res200": 2.42e-05,
    }
    assert "full" not in rows["Cosmo et al. (isospectralization) [paper, COMA]"]  # OOM


def test_seeds_are_aggregated_mean_and_sample_std(runs, tmp_path):
    seeds = [_run(tmp_path / "s", str(i), 30, True, b, seed=i) for i, b in enumerate((1e-5, 3e-5))]
    columns, rows = table1([load_run(p) for p in [*seeds, runs["norho30"]]], k=30)
    mean, std = rows["Ours (n=2)"]["full"]
    assert mean == pytest.approx(2e-5)
    assert std == pytest.approx(math.sqrt(2) * 1e-5)  # sample std of (1, 3)·1e-5
    md = format_markdown_table(columns, rows)
    assert "| Ours (n=2) | 2.00 ± 1.41 | 4.00 ± 2.83 |" in md
    # An option changed from the defaults (here ρ's raw output) is its own row, not a seed.
    raw = _run(tmp_path / "s", "raw", 30, True, 5e-5, seed=0)
    with open(raw / ".hydra" / "config.yaml", "a") as fh:
        fh.write("model:\n  standardize_spectrum: false\n")
    _, rows = table1([load_run(p) for p in [*seeds, raw]], k=30)
    assert rows["Ours, raw ρ output (n=1)"]["full"][0] == pytest.approx(5e-5)
    assert rows["Ours (n=2)"]["full"][0] == pytest.approx(2e-5)
    other = load_run(_run(tmp_path / "s", "late", 30, True, 1e-5, epochs=200))
    with pytest.raises(ValueError, match="differ in configuration"):
        table1([load_run(p) for p in seeds] + [other], k=30)


def test_runs_that_differ_in_alpha_are_not_averaged_as_seeds(tmp_path):
    from spec2shape.evaluation.report import name_differing_alphas

    def run(name, alpha, base, seed):
        path = _run(tmp_path, name, 30, True, base, seed=seed)
        with open(path / ".hydra" / "config.yaml", "a") as fh:
            fh.write(f"model:\n  alpha: {alpha}\n")
        return load_run(path)

    loaded = [
        run("a", "1.6e-05", 1e-5, 1),
        run("b", "1.6e-05", 3e-5, 2),
        run("c", "1.0e-4", 9e-5, 1),
    ]
    assert [r.alpha for r in loaded] == [1.6e-5, 1.6e-5, 1e-4]
    with pytest.raises(ValueError, match="differ in configuration"):  # unlabelled: refused
        table1(loaded, k=30)
    name_differing_alphas(loaded)  # the most frequent α (1.6e-5) is the reference
    _, rows = table1(loaded, k=30)
    assert rows["Ours (n=2)"]["full"][0] == pytest.approx(2e-5)
    assert rows["Ours, α = 0.0001 (n=1)"]["full"][0] == pytest.approx(9e-5)


def test_equal_values_have_zero_std():
    from spec2shape.evaluation.report import aggregate

    # np.std(ddof=1) of three 0.1s is 1.7e-17, not 0 (the mean is not exactly 0.1)
    assert aggregate([0.1, 0.1, 0.1]) == (pytest.approx(0.1), 0.0)
    assert aggregate([1.0, 3.0])[1] == pytest.approx(math.sqrt(2))


def test_table2_sorted_by_k_with_paper_rows(runs):
    results = [load_run(p) for p in runs.values()]
    _, rows = table2(results)
    ours_rows = [r for r in rows if r.startswith("Ours, k=")]
    assert ours_rows == ["Ours, k=15 (n=1)", "Ours, k=30 (n=1)", "Ours, k=60 (n=1)"]
    assert rows["Ours, k=60 (n=1)"]["res500"][0] == pytest.approx(9e-5)
    assert rows["k=15 [paper, COMA]"]["full"] == paper.TABLE2[15][None] == 3.74e-5
    with pytest.raises(ValueError, match="no mesh run with k=45"):
        table1(results, k=45)


def test_markdown_scales_to_1e5():
    md = format_markdown_table(["full", "res500"], {"Ours": {"full": 1.61e-5}})
    assert md.splitlines()[0] == "| method | full res. | 500 v |"
    assert md.splitlines()[2] == "| Ours | 1.61 | – |"
    assert choose_scale([1.61e-5, 4e-5]) == pytest.approx(1e5)
    assert choose_scale([0.39, 2.0]) == pytest.approx(1.0)  # synthetic data: no ×1e-5
    assert choose_scale([0.0, 1e-15, 3e-2, 5e-2]) == pytest.approx(100.0)  # median decides
    assert choose_scale([]) == 1.0


def test_write_report_and_cli_with_glob(runs, tmp_path):
    written = write_report(
        [str(tmp_path / "multirun" / "*"), str(runs["norho30"])], tmp_path / "report"
    )
    with open(written["table1_csv"]) as fh:
        t1 = list(csv.reader(fh))
    assert t1[0][:3] == ["method", "full", "full_std"]
    assert [r[0] for r in t1[1:4]] == ["Ours (n=1)", "Ours without ρ (n=1)", "NN (n=1)"]
    md = written["report_md"].read_text()
    assert "| Ours, k=15 (n=1) | 2.00 | 4.00 | 6.00 | 8.00 |" in md
    assert "[paper, COMA]" in md and "data units²" in md
    # The CLI: OmegaConf-style overrides, glob expanded by the script.
    out = tmp_path / "cli"
    script = Path(__file__).resolve().parents[1] / "src" / "report.py"
    res = subprocess.run(
        [
            sys.executable,
            str(script),
            f"runs=[{tmp_path}/multirun/*,{runs['norho30']}]",
            f"out={out}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert (out / "table2.csv").is_file() and (out / "report.md").is_file()
    bad = subprocess.run(
        [sys.executable, str(script), f"runs=[{tmp_path}/nothing*]"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode != 0 and "matches no directory" in bad.stderr
    old = subprocess.run(
        [sys.executable, str(script), f"runs=[{runs['norho30']}]", f"out_dir={out}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert old.returncode == 2 and f"out_dir= is spelled out= now: pass out={out}" in old.stderr


def test_dataset_length_unit_converts_our_rows_to_square_metres(tmp_path):
    """Data in cm: our squared errors shrink by 1e-4; the paper's rows (m²) do not."""
    from spec2shape.data.store import write_dataset

    data = write_dataset(
        tmp_path / "cm.h5",
        vertices=np.zeros((2, 3, 3)),
        faces=np.array([[0, 1, 2]]),
        K=2,
        attrs={"length_unit": "cm"},
    )
    run = _run(tmp_path / "runs", "0", 15, True, 2e-1, dataset=data)  # 0.2 cm² = 2e-5 m²
    written = write_report([str(run)], tmp_path / "report_m")
    md = written["report_md"].read_text()
    assert "×1e-5 m²" in md and "| Ours, k=15 (n=1) | 2.00 |" in md
    with open(written["table2_csv"]) as fh:
        rows = {r[0]: r[1:] for r in csv.reader(fh)}
    assert math.isclose(float(rows["Ours, k=15 (n=1)"][0]), 2e-5, rel_tol=1e-12)
    assert float(rows["k=15 [paper, COMA]"][0]) == paper.TABLE2[15][None]  # left in m²
    # Files without the attribute: length_unit_m says it.
    legacy = _run(tmp_path / "runs", "1", 15, True, 2e-1)
    md = write_report([str(legacy)], tmp_path / "r2", length_unit_m=0.01)["report_md"]
    assert "| Ours, k=15 (n=1) | 2.00 |" in md.read_text()


def test_recorded_length_unit_needs_no_dataset_file(tmp_path, caplog):
    """The unit recorded in shape_from_spectrum.json wins; the dataset file is not opened
    (here it does not even exist). Older JSONs without it fall back to the file, saying so."""
    import logging

    run = _run(tmp_path / "runs", "0", 15, True, 2e-1, dataset=tmp_path / "gone.h5",
               length_unit="cm")  # fmt: skip
    assert load_run(run).length_unit_m == 0.01
    md = write_report([str(run)], tmp_path / "r")["report_md"].read_text()
    assert "×1e-5 m²" in md and "| Ours, k=15 (n=1) | 2.00 |" in md
    data = write_dataset_with_unit(tmp_path / "mm.h5", "mm")
    old = _run(tmp_path / "runs", "1", 15, True, 2e-1, dataset=data)
    with caplog.at_level(logging.INFO, logger="spec2shape.evaluation.report"):
        assert load_run(old).length_unit_m == 0.001
    assert "records no length_unit" in caplog.text and "mm.h5" in caplog.text


def write_dataset_with_unit(path, unit):
    from spec2shape.data.store import write_dataset

    return write_dataset(path, vertices=np.zeros((2, 3, 3)), faces=np.array([[0, 1, 2]]), K=2,
                         attrs={"length_unit": unit})  # fmt: skip


def test_gradient_ratios_from_tensorboard_events(runs, tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    from spec2shape.evaluation.report import gradient_ratios

    writer = SummaryWriter(str(runs["ours30"] / "tensorboard"))
    for step, ratio in enumerate((0.1, 0.2, 0.9)):
        writer.add_scalar("train/grad_encoder/rho_over_recon", ratio, step)
    writer.close()
    run = load_run(runs["ours30"])
    assert run.grad_ratios["rho_over_recon"] == pytest.approx(0.2)  # the median
    ((label, values),) = gradient_ratios([run]).items()
    assert "k=30, ρ=yes, 100 epochs (n=1)" in label
    assert values["rho_over_recon"][0] == pytest.approx(0.2)


def test_table1_and_table2_carry_the_ridge_and_mean_shape_rows(tmp_path):
    paths = []
    for seed, ridge in enumerate((4e-5, 6e-5)):
        path = _run(tmp_path / "r", str(seed), 30, True, 1e-5, seed=seed)
        csv_path = path / "evaluation" / "shape_from_spectrum.csv"
        columns, rows = read_results_csv(csv_path)
        rows["ridge"] = {c: ridge for c in columns}
        rows["mean_shape"] = {c: 9e-5 for c in columns}
        write_table(csv_path, columns, rows)
        paths.append(path)
    results = [load_run(p) for p in paths]
    _, rows = table1(results, k=30)
    assert rows["Ridge λ → X (n=2)"]["full"][0] == pytest.approx(5e-5)
    assert rows["Ridge λ → X (n=2)"]["full"][1] == pytest.approx(math.sqrt(2) * 1e-5)
    assert rows["Training mean shape (n=2)"]["res200"][0] == pytest.approx(9e-5)
    _, rows2 = table2(results)
    assert rows2["Ridge λ → X, k=30 (n=2)"]["res500"][0] == pytest.approx(5e-5)


def test_variant_labels_of_the_authors_preset_and_detach():
    from spec2shape.evaluation.report import _variant

    authors = {"standardize_spectrum": False, "shape_normalization": "unit",
               "pi": {"bn_momentum": 0.01}}  # fmt: skip
    assert _variant(authors) == "authors' parametrisation"
    assert _variant({"standardize_spectrum": False}) == "raw ρ output"
    assert _variant({"shape_normalization": "vertex", "detach_latent": True}) == (
        "ρ, π detached from E"
    )


def test_no_printed_row_reads_zero_when_rows_differ_in_scale():
    """Ours ≈ 0.3 m² (synthetic), the paper's ≈ 1e-5 m² (faces): one scale, no 0.00 cells."""
    from spec2shape.evaluation.report import _all_values
    from spec2shape.evaluation.tables import choose_scale, format_markdown_table

    rows = {"ours": {"a": (0.329, 0.01)}, "paper [paper, COMA]": {"a": 1.7e-5}}
    scale = choose_scale(_all_values(rows))
    table = format_markdown_table(["a"], rows, scale=scale)
    cells = [line.split("|")[2].strip() for line in table.splitlines()[2:]]
    assert not any(c.split(" ± ")[0] in ("0.00", "-0.00") for c in cells), table
    # Read back, each cell is its value times the scale (3 significant digits).
    assert float(cells[0].split(" ± ")[0]) == pytest.approx(0.329 * scale, rel=1e-2)
    assert float(cells[1]) == pytest.approx(1.7e-5 * scale, rel=1e-2)
