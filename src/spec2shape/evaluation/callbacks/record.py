"""One committed record per run: :class:`RunRecord` appends a run's provenance and every
Table-1 number to a results CSV (``callbacks=[default,evaluation,record]``).

The CSV is long-form, one line per (metric, resolution) of a run, every line of a run
sharing its ``run_id`` and provenance (git commit and whether the tree was dirty, the
Hydra overrides, task name, fold and its test / validation identities, seeds, epochs trained,
tested checkpoint, wall times, run directory). Metrics: the :class:`ShapeFromSpectrumTable`
rows (``model`` = D(π(λ)), ``nn_spectrum``, ``ridge``, ``mean_shape``, ``sampling_floor``)
at every resolution column, converted to ×1e-5 m² (the paper's unit); ``pca_floor`` (mesh
mode: the test shapes projected on the first ``latent_dim`` principal components of the
training shapes, the floor of a linear autoencoder with the model's code size, full
resolution only); and the scalar ``test/*`` metrics the model logged (data units, as
logged: unit ``data``).

Appends are atomic: the header is checked and all of a run's lines are written with one
``write`` under an exclusive ``flock``, so concurrent runs never interleave; a file whose
header differs is left untouched (the record goes to ``<run dir>/record.csv`` only, which is
always written, and the error is logged).
"""

from __future__ import annotations

import csv
import fcntl
import io
import logging
import math
import os
import subprocess
import time
import uuid
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytorch_lightning as pl

from spec2shape.data.schema import length_unit_metres
from spec2shape.errors import InputError
from spec2shape.evaluation.callbacks.common import attached_datamodule

log = logging.getLogger(__name__)

__all__ = ["RunRecord", "RECORD_FIELDS", "append_records", "read_records", "pca_floor"]

RECORD_FIELDS = (
    "run_id", "finished_utc", "commit", "dirty", "task_name", "overrides", "fold",
    "test_identity", "val_identity", "seed", "data_seed", "epochs", "tested_ckpt",
    "train_s", "wall_s", "run_dir", "metric", "resolution", "value", "unit",
)  # fmt: skip
PAPER_UNIT = "1e-5 m2"


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_state(
    root: str | os.PathLike | None = None, ignore: str | os.PathLike | None = None
) -> tuple[str, bool | None]:
    """(commit, dirty) of the repository holding ``root`` (default: this package's source);
    ("unknown", None) outside git. Dirty = tracked files modified, apart from ``ignore``
    (the record file itself: the records earlier runs appended to it do not make the code
    that a later run starts with differ from the commit)."""
    root = Path(root) if root is not None else Path(__file__).resolve().parent
    commit = _git(root, "rev-parse", "HEAD")
    if commit is None:
        return "unknown", None
    pathspec = []
    top = _git(root, "rev-parse", "--show-toplevel")
    if ignore is not None and top is not None:
        try:
            rel = Path(ignore).resolve().relative_to(Path(top).resolve())
        except ValueError:  # the record file is outside this repository
            rel = None
        if rel is not None:
            pathspec = ["--", ":(top)", f":(top,exclude){rel.as_posix()}"]
    status = _git(root, "status", "--porcelain", "--untracked-files=no", *pathspec)
    return commit, bool(status)


def pca_floor(train_x: np.ndarray, test_x: np.ndarray, rank: int) -> float:
    """Mean over test shapes of the mean squared vertex distance of their projection on the
    first ``rank`` principal components of the training shapes (data units²)."""
    train_x = np.asarray(train_x, np.float64)
    test_x = np.asarray(test_x, np.float64)
    centre = train_x.mean(0)
    _, _, vt = np.linalg.svd((train_x - centre).reshape(len(train_x), -1), full_matrices=False)
    basis = vt[:rank]
    y = (test_x - centre).reshape(len(test_x), -1)
    residual = (y @ basis.T) @ basis - y
    return float((residual.reshape(test_x.shape) ** 2).sum(-1).mean(-1).mean())


def _header_line() -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(RECORD_FIELDS)
    return buf.getvalue()


def append_records(path: str | os.PathLike, rows: list[dict]) -> Path:
    """Append ``rows`` (dicts over :data:`RECORD_FIELDS`) to ``path`` atomically.

    The header is written when the file is new or empty, and checked otherwise: a file with
    another header raises :class:`InputError` and is not modified.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=RECORD_FIELDS, lineterminator="\n")
    for row in rows:
        unknown = set(row) - set(RECORD_FIELDS)
        if unknown:
            raise InputError(f"record fields {sorted(unknown)} are not in RECORD_FIELDS")
        writer.writerow(row)
    header = _header_line()
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        size = os.fstat(fd).st_size
        first = os.pread(fd, len(header.encode()) + 1, 0).decode(errors="replace")
        if size and not first.startswith(header):
            raise InputError(
                f"{path}: its header is not the record header ({','.join(RECORD_FIELDS)}); "
                f"found {first.splitlines()[0] if first else ''!r}. Not appended; record to "
                "a new file (callbacks.record.path=...)."
            )
        data = ("" if size else header) + buf.getvalue()
        if size and not os.pread(fd, 1, size - 1) == b"\n":
            data = "\n" + data  # an interrupted last line stays on its own line
        os.write(fd, data.encode())
        os.fsync(fd)
    finally:
        os.close(fd)  # releases the lock
    return path


def read_records(path: str | os.PathLike) -> list[dict[str, str]]:
    """The lines of a record CSV (header checked)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != RECORD_FIELDS:
            raise InputError(f"{path}: not a record CSV (header {reader.fieldnames})")
        return [row for row in reader if row.get("metric")]


class RunRecord(pl.Callback):
    """Append this run's record to ``path`` at the end of testing (module docstring).

    Parameters
    ----------
    path : path-like
        The results CSV (e.g. ``docs/results/ict_coma/runs.csv``, committed).
    task_name, seed, data_seed : optional
        From the run config (``${task_name}``, ``${seed}``, ``${data.seed}``).
    output_dir : path-like, optional
        The run directory (``${paths.output_dir}``); ``record.csv`` is written there too.
    root_dir : path-like, optional
        Repository root for ``git`` and for relative run directories (default: this
        package's repository).
    overrides : list of str, optional
        The run's overrides (default: Hydra's ``overrides.task`` when Hydra runs).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        task_name: str | None = None,
        seed: int | None = None,
        data_seed: int | None = None,
        output_dir: str | os.PathLike | None = None,
        root_dir: str | os.PathLike | None = None,
        overrides: list[str] | None = None,
    ):
        super().__init__()
        self.path = Path(path)
        self.task_name, self.seed, self.data_seed = task_name, seed, data_seed
        self.output_dir = None if output_dir is None else Path(output_dir)
        self.root_dir = None if root_dir is None else Path(root_dir)
        self.overrides = None if overrides is None else list(overrides)
        self._t0 = time.time()
        self._git: tuple[str, bool | None] | None = None
        self._train_t0: float | None = None
        self.train_s: float | None = None
        self.rows: list[dict] = []

    def setup(self, trainer, pl_module, stage: str) -> None:
        self._t0 = min(self._t0, time.time())
        if self._git is None:  # the code the run starts with (a later commit is not it)
            self._git = git_state(self.root_dir, ignore=self.path)

    def on_train_start(self, trainer, pl_module) -> None:
        self._train_t0 = time.time()

    def on_train_end(self, trainer, pl_module) -> None:
        if self._train_t0 is not None:
            self.train_s = time.time() - self._train_t0

    def _overrides(self) -> str:
        if self.overrides is not None:
            return " ".join(self.overrides)
        try:
            from hydra.core.hydra_config import HydraConfig

            if HydraConfig.initialized():
                return " ".join(HydraConfig.get().overrides.task)
        except Exception:  # noqa: BLE001 - provenance is best effort outside Hydra
            pass
        return ""

    def _metrics(self, trainer, pl_module, dm) -> list[tuple[str, str, float, str]]:
        unit = getattr(dm, "length_unit", "m")
        to_paper = length_unit_metres(unit) ** 2 / 1e-5  # data unit² → ×1e-5 m²
        out = []
        from spec2shape.evaluation.callbacks.shape_from_spectrum import ShapeFromSpectrumTable

        for cb in trainer.callbacks:
            if isinstance(cb, ShapeFromSpectrumTable):
                for row, by_col in cb.results.items():
                    if row in cb.extra_results:
                        continue  # other runs' rows, recorded by those runs
                    for col, value in by_col.items():
                        if not math.isnan(value):
                            out.append((row, col, value * to_paper, PAPER_UNIT))
        if getattr(dm, "mode", "mesh") == "mesh" and "test" in dm.split_sizes:
            rank = int(pl_module.hparams.get("latent_dim", dm.k))
            floor = pca_floor(dm.train_shapes(), dm.split_shapes("test"), rank)
            out.append(("pca_floor", "full", floor * to_paper, PAPER_UNIT))
        for name, value in sorted(trainer.callback_metrics.items()):
            if name.startswith("test/") and not name.startswith("test/sfs_table/"):
                out.append((name, "full", float(value), "data"))
        return out

    def on_test_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        dm = attached_datamodule(trainer, "RunRecord")
        commit, dirty = self._git or git_state(self.root_dir, ignore=self.path)
        info = getattr(dm, "fold_info", None) or {}
        run_dir = self.output_dir or Path(trainer.default_root_dir)
        root = self.root_dir or Path(__file__).resolve().parents[4]
        try:
            run_dir = Path(os.path.relpath(Path(run_dir).resolve(), root.resolve()))
        except ValueError:
            pass
        ckpt = getattr(trainer, "ckpt_path", None)
        common = {
            "run_id": uuid.uuid4().hex[:12],
            "finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "commit": commit,
            "dirty": "" if dirty is None else str(dirty).lower(),
            "task_name": self.task_name or "",
            "overrides": self._overrides(),
            "fold": "" if getattr(dm, "fold", None) is None else dm.fold,
            "test_identity": info.get("test_identity", ""),
            "val_identity": info.get("val_identity", ""),
            "seed": "" if self.seed is None else self.seed,
            "data_seed": "" if self.data_seed is None else self.data_seed,
            "epochs": trainer.current_epoch,
            "tested_ckpt": "" if not ckpt else Path(ckpt).name,
            "train_s": "" if self.train_s is None else f"{self.train_s:.1f}",
            "wall_s": f"{time.time() - self._t0:.1f}",
            "run_dir": str(run_dir),
        }
        self.rows = [
            {**common, "metric": m, "resolution": r, "value": repr(float(v)), "unit": u}
            for m, r, v, u in self._metrics(trainer, pl_module, dm)
        ]
        # The shared CSV first, then the run's own copy: a run directory with record.csv has
        # its record in the shared file (what a resumable queue checks).
        try:
            append_records(self.path, self.rows)
            log.info(
                "record %s: %d lines appended to %s", common["run_id"], len(self.rows), self.path
            )
        except InputError as err:
            log.error("record not appended: %s", err)
        if self.output_dir is not None:
            local = self.output_dir / "record.csv"
            if local.exists():
                local.unlink()  # a re-test rewrites this run's own copy
            append_records(local, self.rows)
