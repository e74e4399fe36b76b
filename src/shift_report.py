"""Merge the distribution-shift tables of several runs into mean ± std per latent choice.

Usage (OmegaConf-style; globs are expanded here: double-quote them inside the list, a bare
``*`` is a YAML alias)::

    python src/shift_report.py \
        'groups={autoencoder:["outputs/ae/*"], pca:["outputs/pca/*"], ict:["outputs/ict/*"]}' \
        [out=outputs/shift_report.md]

Each directory must hold (anywhere below it) the ``distribution_shift.csv`` written by the
DistributionShiftTable callback (``python src/eval.py ckpt_path=...`` or training with
``'callbacks=[default,distribution_shift]'``). Prints the Markdown table (mean ± std over
the runs of each group, ddof=1) and writes it to ``out`` when given.
"""

import glob
import logging
from pathlib import Path

from omegaconf import OmegaConf

from spec2shape.cli import DEBUG_FLAG, run_main
from spec2shape.errors import ConfigError
from spec2shape.evaluation.shift import aggregate_shift_tables


def main(argv: list[str]) -> int:
    argv = [a for a in argv if a != DEBUG_FLAG]
    cfg = OmegaConf.merge(OmegaConf.create({"groups": None, "out": None}), OmegaConf.from_cli(argv))
    if not cfg.groups:
        raise ConfigError("groups={label:[dir_or_glob,...],...} is required.")
    groups = {}
    for label, patterns in cfg.groups.items():
        patterns = [patterns] if isinstance(patterns, str) else list(patterns)
        groups[str(label)] = sorted(p for pat in patterns for p in (glob.glob(pat) or [pat]))
    _, rows, md = aggregate_shift_tables(groups)
    runs = {label: len(dirs) for label, dirs in groups.items()}
    text = f"Runs per group: {runs}\n\n{md}\n"
    print(text)
    if cfg.out:
        Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
        Path(cfg.out).write_text(text)
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_main("shift_report", main)
