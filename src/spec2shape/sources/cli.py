"""Pieces shared by the ``data_prep/`` command-line scripts.

:class:`HelpFormatter` keeps a script's docstring layout in ``--help`` and shows every
option's default;
:func:`add_prep_arguments` adds the spectrum and rebuild options most scripts take,
:func:`prep_options` turns them into the ``PrepOptions`` every ``prepare_*`` function takes, and
:func:`run_prep` runs a preparation with logging set up inside the entry scripts' error
surface (:func:`spec2shape.cli.user_errors`: a bad input or option is one message and exit
status 2, a bug keeps its traceback); shapes whose spectra failed give exit status 1; an
``--out`` that cannot be written is refused before any work (``out=``); Ctrl-C is one line
and exit status 130 (128 + SIGINT).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable

from spec2shape.cli import debug_requested, user_errors
from spec2shape.config import check_float, check_output_file
from spec2shape.data.spectra import SpectraFailedError
from spec2shape.errors import ConfigError
from spec2shape.sources.common import PrepOptions


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """The script's docstring as written, and ``(default: …)`` after every option's help.

    Defaults that say nothing (``None``, and ``False`` of on/off flags) are not shown.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None or action.default is False:
            return action.help or ""
        return super()._get_help_string(action)


def add_prep_arguments(
    parser: argparse.ArgumentParser,
    *,
    k: bool = True,
    spectra: bool = True,
    workers_help: str = "spectrum processes",
) -> None:
    """Add ``--k --order --workers --seed --overwrite --no-spectra --no-progress``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    k : bool
        Add ``--k`` (eigenvalues stored, default 60); False where the script defines its own.
    spectra : bool
        Add ``--no-spectra`` (write shapes only).
    workers_help : str
        Help text of ``--workers`` (what the processes are used for).
    """
    if k:
        parser.add_argument("--k", type=int, default=60, help="eigenvalues λ1..λk stored")
    parser.add_argument(
        "--order", type=int, default=3, choices=(1, 2, 3), help="FEM degree (3 = cubic)"
    )
    parser.add_argument("--workers", type=int, default=1, help=workers_help)
    parser.add_argument("--seed", type=int, default=0, help="seed of the split and sampling")
    parser.add_argument(
        "--overwrite", action="store_true", help="rebuild an existing --out from scratch"
    )
    if spectra:
        parser.add_argument("--no-spectra", action="store_true", help="write shapes only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


SPLIT_TOLERANCE = 1e-3  # |train + val + test - 1| accepted (0.333,0.333,0.333 is a third each)


def split_fractions(text: str, flag: str = "--split") -> list[float]:
    """``"train,val,test"`` as three non-negative fractions summing to 1, else a
    :class:`~spec2shape.errors.ConfigError` naming ``flag`` (never silently renormalised)."""
    parts = [part.strip() for part in str(text).split(",")]
    example = f"e.g. {flag} 0.8,0.1,0.1"
    if len(parts) != 3:
        raise ConfigError(
            f"{flag} {text}: expected three fractions train,val,test, got {len(parts)}; {example}."
        )
    values = [check_float(part, f"{flag} fraction", minimum=0, fix=example) for part in parts]
    total = sum(values)
    if abs(total - 1) > SPLIT_TOLERANCE:
        raise ConfigError(
            f"{flag} {text}: the fractions sum to {total:g}, not 1; pass train,val,test "
            f"fractions that add up to 1, {example}."
        )
    return values


def prep_options(args: argparse.Namespace) -> PrepOptions:
    """The :class:`~spec2shape.sources.common.PrepOptions` of the :func:`add_prep_arguments`
    flags (``--k --order --workers --seed --overwrite --no-progress``, and ``--no-spectra``
    where the parser has it)."""
    return PrepOptions(
        K=args.k,
        order=args.order,
        workers=args.workers,
        seed=args.seed,
        overwrite=args.overwrite,
        spectra=not getattr(args, "no_spectra", False),
        progress=not args.no_progress,
    )


EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's status of a command stopped by Ctrl-C


def run_prep(
    name: str, prepare: Callable[[], object], *, timed: bool = False, out: str | None = None
) -> int:
    """Set up logging and run ``prepare``; the exit status of a ``data_prep`` script.

    Parameters
    ----------
    name : str
        Logger name of the script's messages.
    prepare : callable () -> object
        Runs the preparation.
    timed : bool
        Log ``wrote <result> in <seconds> s`` afterwards (``prepare`` returns the file).
    out : str, optional
        The script's ``--out`` file, refused before ``prepare`` runs when it is a folder or
        cannot be written (:func:`spec2shape.config.check_output_file`).

    Returns
    -------
    int
        0 on success; 1 if ``prepare`` raised
        :class:`~spec2shape.data.spectra.SpectraFailedError` (the message is logged); 130
        on Ctrl-C (one line on stderr, no traceback unless ``--debug``).

    Raises
    ------
    SystemExit
        Status 2 after printing the message of a
        :class:`~spec2shape.errors.Spec2ShapeError` (bad input file or option).
    """
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    log = logging.getLogger(name)
    t0 = time.perf_counter()
    try:
        with user_errors(name):
            if out is not None:
                check_output_file(out, "--out")
            try:
                result = prepare()
            except SpectraFailedError as exc:
                log.error("%s", exc)
                return 1
    except KeyboardInterrupt:
        if debug_requested():
            raise
        print(
            f"{name}: interrupted (Ctrl-C); what was completely written is kept, run the same "
            "command again to continue.",
            file=sys.stderr,
            flush=True,
        )
        return EXIT_INTERRUPTED
    if timed:
        log.info("wrote %s in %.1f s", result, time.perf_counter() - t0)
    return 0
