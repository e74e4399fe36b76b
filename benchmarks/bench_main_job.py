"""The main job end to end: ``python src/train.py`` on a fresh data directory, repeated.

    python benchmarks/bench_main_job.py [--repeats 3] [--record FILE.csv] [-- <train overrides>]

Each repeat runs the README's first command (setup excluded) exactly as a new user gets it:
a fresh ``SPEC2SHAPE_DATA_DIR`` (so the 1,500 synthetic shapes and their cubic-FEM spectra
are generated) and a fresh ``paths.log_dir``, then reads the phases off the run's own log
lines (their timestamps): start-up, generation, spectra (the ``computed in`` line), training
(spectra done → ``Trainer.fit`` stopped; includes the datamodule set-up and the baselines'
fit), test and exit. CPU is the children's user + system time (all worker processes), load
the 1-minute load average before and after. Every repeat appends one row to ``--record`` (a
committed per-run record: the numbers in ``docs/benchmarks.md`` come from it) with the
headline it printed, so a timing always comes with the result it produced.

Prints a Markdown table of the repeats and their median. Extra arguments after ``--`` go to
``src/train.py`` (e.g. ``-- trainer.max_epochs=50``).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAMP = re.compile(r"^\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3})\]")
FIELDS = (
    "finished_utc", "commit", "dirty", "args", "wall_s", "startup_s", "generation_s",
    "spectra_s", "training_s", "test_exit_s", "cpu_s", "load_before", "load_after",
    "ours_m2", "nn_m2", "ridge_m2", "mean_m2", "python", "torch", "machine",
)  # fmt: skip


def _stamp(line: str) -> float | None:
    m = STAMP.match(line)
    if not m:
        return None
    when = datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S,%f").replace(tzinfo=timezone.utc)
    return when.timestamp()


def _first(lines: list[str], needle: str) -> tuple[float | None, str]:
    for line in lines:
        if needle in line and _stamp(line) is not None:
            return _stamp(line), line
    return None, ""


def _headline(text: str, label: str) -> str:
    m = re.search(rf"^\s*{re.escape(label)}\s+([0-9.eE+-]+)", text, flags=re.M)
    return m.group(1) if m else ""


def phases(log: str, t0: float, t_end: float) -> dict[str, float | str]:
    """The phase durations of one ``src/train.py`` log (wall-clock epoch seconds ``t0``,
    ``t_end`` around the process). Missing phases (a cached file) are left empty."""
    lines = log.splitlines()
    t_prep, _ = _first(lines, "missing: preparing it")
    t_wrote, _ = _first(lines, "][spec2shape.data.writer][INFO] - wrote")
    t_spec, spec_line = _first(lines, "spectra computed in")
    t_fit, _ = _first(lines, "`Trainer.fit` stopped")
    first = next((_stamp(line) for line in lines if _stamp(line) is not None), None)
    out: dict[str, float | str] = {"wall_s": round(t_end - t0, 1)}
    out["startup_s"] = round((t_prep or first or t0) - t0, 1)
    out["generation_s"] = round(t_wrote - t_prep, 1) if t_prep and t_wrote else ""
    m = re.search(r"computed in ([0-9.]+) s", spec_line)
    out["spectra_s"] = float(m.group(1)) if m else ""
    start_training = t_spec or t_wrote or first
    out["training_s"] = round(t_fit - start_training, 1) if t_fit and start_training else ""
    out["test_exit_s"] = round(t_end - t_fit, 1) if t_fit else ""
    out["ours_m2"] = _headline(log, "ours D(π(λ))")
    out["nn_m2"] = _headline(log, "NN by spectrum")
    out["ridge_m2"] = _headline(log, "ridge λ → X")
    out["mean_m2"] = _headline(log, "training mean shape")
    return out


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True).stdout.strip()


def run_once(train_args: list[str], workdir: Path) -> dict[str, float | str]:
    env = {**os.environ, "SPEC2SHAPE_DATA_DIR": str(workdir / "data")}
    cmd = [sys.executable, "src/train.py", f"paths.log_dir={workdir / 'logs'}", *train_args]
    load_before = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.time()
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    t_end = time.time()
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"bench_main_job: src/train.py failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    row = phases(proc.stdout + proc.stderr, t0, t_end)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    import torch

    row.update(
        finished_utc=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        commit=_git("rev-parse", "HEAD"),
        dirty=str(bool(_git("status", "--porcelain", "--untracked-files=no"))).lower(),
        args=" ".join(train_args),
        cpu_s=round(cpu, 1),
        load_before=round(load_before, 2),
        load_after=round(os.getloadavg()[0], 2),
        python=platform.python_version(),
        torch=torch.__version__,
        machine=f"{platform.machine()} {os.cpu_count()} cores {platform.processor() or ''}".strip(),
    )
    return row


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    train_args = argv[argv.index("--") + 1 :] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--record", type=Path, default=None, help="CSV to append rows to")
    args = parser.parse_args(own)
    rows = []
    for i in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="s2s-main-job-") as tmp:
            rows.append(run_once(train_args, Path(tmp)))
        print(f"repeat {i + 1}/{args.repeats}: {rows[-1]['wall_s']} s", file=sys.stderr)
        if args.record is not None:
            new = not args.record.exists()
            with args.record.open("a", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    writer.writeheader()
                writer.writerow(rows[-1])
    cols = ("wall_s", "startup_s", "generation_s", "spectra_s", "training_s", "test_exit_s",
            "cpu_s", "load_before", "load_after", "ours_m2")  # fmt: skip
    print("| repeat | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for i, row in enumerate(rows, 1):
        print(f"| {i} | " + " | ".join(str(row[c]) for c in cols) + " |")
    med = [
        statistics.median(float(r[c]) for r in rows) if all(r[c] != "" for r in rows) else ""
        for c in cols
    ]
    print("| median | " + " | ".join(f"{m:g}" if m != "" else "" for m in med) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
