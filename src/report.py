"""Merge several runs (several seeds per configuration) into the paper's Tables 1 and 2,
Fig. 11 and the encoder gradient ratios, with the paper's numbers beside ours.

Usage (OmegaConf/Hydra-style overrides; globs are expanded here, so quote them)::

    python src/report.py 'runs=[outputs/i10/runs/*]' [out=outputs/report] \
        [table1_k=30] [length_unit_m=0.01]

Cells are mean ± sample std over the seeds of one configuration (k, ρ, encoder, epochs).
Errors are converted to m² with the dataset file's ``length_unit``; ``length_unit_m``
(metres per data unit) is only for files written without that attribute.

Each run directory must contain (anywhere below it) the ``shape_from_spectrum.csv`` written
by ``python src/eval.py`` / the ShapeFromSpectrumTable callback. Writes ``table1.csv``,
``table2.csv``, ``fig11.csv`` and ``report.md`` to ``out`` (a directory; the spelling of
every CLI's output location, docs/architecture.md).
"""

import logging
import time

from omegaconf import OmegaConf

from spec2shape.cli import DEBUG_FLAG, run_main
from spec2shape.config import check_float, check_int, check_output_dir
from spec2shape.errors import ConfigError
from spec2shape.evaluation.report import write_report

DEFAULTS = {"runs": None, "out": None, "table1_k": 30, "length_unit_m": None}
# Old spellings, refused with the new one.
RENAMED = {"out_dir": "out"}


def main(argv: list[str]) -> int:
    argv = [a for a in argv if a != DEBUG_FLAG]
    cfg = OmegaConf.merge(OmegaConf.create(DEFAULTS), OmegaConf.from_cli(argv))
    renamed = [key for key in RENAMED if key in cfg]
    if renamed:
        key = renamed[0]
        raise ConfigError(f"{key}= is spelled {RENAMED[key]}= now: pass {RENAMED[key]}={cfg[key]}")
    unknown = sorted(set(cfg) - set(DEFAULTS))
    if unknown:
        raise ConfigError(
            f"unknown keys {unknown}; expected runs=[dir_or_glob,...] and optionally "
            "out=..., table1_k=..., length_unit_m=..."
        )
    if cfg.runs is None:
        raise ConfigError("runs=[dir_or_glob,...] is required (the run directories to merge).")
    runs = [cfg.runs] if isinstance(cfg.runs, str) else list(cfg.runs)
    out_dir = cfg.out or time.strftime("outputs/report/%Y-%m-%d_%H-%M-%S")
    table1_k = check_int(cfg.table1_k, "table1_k")
    length_unit_m = cfg.length_unit_m
    if length_unit_m is not None:
        length_unit_m = check_float(
            length_unit_m, "length_unit_m", minimum=0, exclusive_minimum=True,
            fix="pass the metres per data unit, e.g. length_unit_m=0.01 for centimetres.",
        )  # fmt: skip
    check_output_dir(out_dir, "out")
    written = write_report(runs, out_dir, table1_k=table1_k, length_unit_m=length_unit_m)
    print(written["report_md"].read_text())
    print(f"written: {', '.join(str(p) for p in written.values())}")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_main("report", main)
