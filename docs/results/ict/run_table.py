"""Per-run table of docs/results/ict/README.md ("Training runs"), from the run directories.

    python docs/results/ict/run_table.py <times.tsv> <run dir> [<run dir> ...]

``times.tsv`` holds one line per run, ``name  rc  start  end  seconds`` (UTC, as written by
the launcher that ran them; the name is the run directory's name). For each run the row
gives the wall time, the best-validation epoch (the ``epoch_XXXX.ckpt`` that
ModelCheckpoint kept), the minimum and final ``val/sfs_error``, the test error of ours and
of the NN baseline at full resolution (``evaluation/shape_from_spectrum.csv``: the
last-epoch weights) and the encoder gradient ratios ``train/grad_encoder/*_over_recon``:
median over the logged steps, then the first and last logged values. Errors are in the
dataset's unit (cm² for ICT; cm for PointNet's unsquared Chamfer validation error).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from spec2shape.evaluation.tables import read_results_csv


def scalars(run: Path) -> dict[str, list[float]]:
    """Every scalar tag of the run's TensorBoard events, in step order."""
    out: dict[str, list[tuple[int, float]]] = {}
    for event in sorted(run.rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(event), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags().get("scalars", []):
            out.setdefault(tag, []).extend((e.step, e.value) for e in acc.Scalars(tag))
    return {tag: [v for _, v in sorted(pairs)] for tag, pairs in out.items()}


def ratio_cell(values: list[float] | None) -> str:
    if not values:
        return "–"
    return f"{np.median(values):.3g} (first {values[0]:.3g}, last {values[-1]:.3g})"


def row(run: Path, timing: list[str]) -> str:
    _, rc, start, end, seconds = timing
    s = scalars(run)
    val = s.get("val/sfs_error", [])
    best = [p.stem.split("_")[-1] for p in (run / "checkpoints").glob("epoch_*.ckpt")]
    _, results = read_results_csv(run / "evaluation" / "shape_from_spectrum.csv")
    minutes, secs = divmod(int(seconds), 60)
    return (
        f"| {run.name} | {rc} | {start}–{end} | {minutes} min {secs:02d} s | "
        f"{int(best[0]) if len(best) == 1 else '?'} | "
        f"{min(val):.4f} / {val[-1]:.4f} | "
        f"{results['model']['full']:.4f} / {results['nn_spectrum']['full']:.4f} | "
        f"{ratio_cell(s.get('train/grad_encoder/rho_over_recon'))} | "
        f"{ratio_cell(s.get('train/grad_encoder/pi_over_recon'))} |"
    )


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    times = {}
    for line in Path(argv[0]).read_text().splitlines():
        fields = line.split("\t")
        if len(fields) == 5:
            times[fields[0]] = fields
    print(
        "| run | rc | start–end (UTC) | wall | best val epoch | val sfs min / final | "
        "test full ours / NN | median ρ/recon | median π/recon |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for run in sorted(Path(p) for p in argv[1:]):
        if run.name not in times:
            raise SystemExit(f"{argv[0]}: no timing line for run {run.name}; add one or drop it.")
        print(row(run, times[run.name]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
