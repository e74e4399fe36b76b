"""The error surface of every entry script: a user error is one message and exit status 2.

Every script (``src/*.py``, ``data_prep/*.py``) runs its work inside :func:`user_errors`:

* a :class:`~spec2shape.errors.Spec2ShapeError` (bad file, bad field, bad config value) is
  printed as ``<prog>: error: <message>`` on stderr — the message names the file or key,
  what was found and the fix — with no traceback, and the process exits with
  :data:`EXIT_USER_ERROR` (2, the status argparse uses for usage errors);
* any other exception is a bug and propagates with its full traceback;
* ``--debug`` (argparse scripts), ``HYDRA_FULL_ERROR=1`` or ``SPEC2SHAPE_DEBUG=1`` re-raise
  the project's errors too, so their traceback shows.

Hydra's ``instantiate`` wraps an error raised by a ``_target_``'s constructor into an
``InstantiationException``; a project error found in that chain is unwrapped, so a bad
``data.batch_size`` reads the same wherever it is checked. Hydra's own composition errors
(unknown key, missing config group, override syntax) never reach the task function: Hydra
prints them as a message without a traceback and exits with status 1.

A Hydra run that fails leaves no directory among the runs: :func:`user_errors` given the
run's ``output_dir`` moves it to ``<paths.log_dir>/failed/<task>/<name>`` (with its
``.hydra/`` and log, for a bug report) unless it holds checkpoints, which are kept in
place so the run can be resumed.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from spec2shape.errors import Spec2ShapeError

__all__ = [
    "EXIT_USER_ERROR",
    "add_debug_flag",
    "debug_requested",
    "hydra_task",
    "move_failed_run",
    "project_error",
    "run_main",
    "user_errors",
]

log = logging.getLogger(__name__)

EXIT_USER_ERROR = 2
DEBUG_FLAG = "--debug"
FAILED_DIR = "failed"


def debug_requested(argv: list[str] | None = None) -> bool:
    """``--debug`` in ``argv`` (default ``sys.argv``), ``HYDRA_FULL_ERROR=1`` or
    ``SPEC2SHAPE_DEBUG=1``: show the traceback of the project's errors too."""
    argv = sys.argv[1:] if argv is None else argv
    env = os.environ.get("HYDRA_FULL_ERROR") == "1" or os.environ.get("SPEC2SHAPE_DEBUG") == "1"
    return env or DEBUG_FLAG in argv


def add_debug_flag(parser) -> None:
    """Add ``--debug`` (full tracebacks) to an argparse parser."""
    parser.add_argument(
        DEBUG_FLAG, action="store_true", help="show the full traceback of every error"
    )


def project_error(exc: BaseException) -> Spec2ShapeError | None:
    """The :class:`Spec2ShapeError` that ``exc`` is, or that Hydra's instantiate wrapped."""
    seen = 0
    while exc is not None and seen < 10:
        if isinstance(exc, Spec2ShapeError):
            return exc
        if type(exc).__name__ != "InstantiationException":
            return None
        exc, seen = exc.__cause__, seen + 1
    return None


def move_failed_run(output_dir: str | os.PathLike, log_dir: str | os.PathLike) -> Path | None:
    """Move a failed run's directory to ``<log_dir>/failed/<task>/<name>``; returns the target.

    Kept where it is (None returned) when it holds a checkpoint (``*.ckpt``: a resumable or
    resumed run) or lies outside ``log_dir`` (a directory the user chose with
    ``hydra.run.dir``/``paths.output_dir``, which is never moved).
    """
    run, root = Path(output_dir).resolve(), Path(log_dir).resolve()
    if not run.is_dir() or next(run.rglob("*.ckpt"), None) is not None:
        return None
    try:
        rel = run.relative_to(root)
    except ValueError:
        return None
    if rel.parts[:1] == (FAILED_DIR,) or len(rel.parts) < 2:
        return None
    # <task>/runs/<time> → failed/<task>/<time>; <task>/multiruns/<time>/<n> → …/<time>_<n>
    target = root / FAILED_DIR / rel.parts[0] / "_".join(rel.parts[2:] or rel.parts[1:])
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(run), str(target))
    return target


def _report(prog: str, err: Spec2ShapeError) -> None:
    print(f"{prog}: error: {err}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def user_errors(
    prog: str,
    *,
    output_dir: str | os.PathLike | None = None,
    log_dir: str | os.PathLike | None = None,
    argv: list[str] | None = None,
) -> Iterator[None]:
    """Run a script's work: project errors → message + exit 2; others keep their traceback.

    Parameters
    ----------
    prog : str
        The script's name, the prefix of the message.
    output_dir, log_dir : path-like, optional
        The Hydra run directory and ``paths.log_dir``: on any failure the run is moved
        aside (:func:`move_failed_run`) and the message says where.
    argv : list of str, optional
        The arguments searched for ``--debug`` (default ``sys.argv[1:]``).
    """
    try:
        yield
    except BaseException as exc:
        failed = isinstance(exc, Exception)
        if isinstance(exc, SystemExit) and exc.code not in (0, None):
            failed = True
        moved = None
        if failed and output_dir is not None and log_dir is not None:
            with contextlib.suppress(OSError):
                moved = move_failed_run(output_dir, log_dir)
        err = project_error(exc) if isinstance(exc, Exception) else None
        shown = err is not None and not debug_requested(argv)
        if shown:
            _report(prog, err)  # the message is the first line of stderr
        if moved is not None:
            print(f"{prog}: the failed run's directory was moved to {moved}", file=sys.stderr)
        if not shown:
            raise
        raise SystemExit(EXIT_USER_ERROR) from None


def run_main(prog: str, main, argv: list[str] | None = None) -> None:
    """``sys.exit(main(argv))`` of an argparse script inside :func:`user_errors`."""
    argv = sys.argv[1:] if argv is None else argv
    with user_errors(prog, argv=argv):
        status = main(argv)
    sys.exit(status or 0)


def hydra_task(script: str, config_name: str, work: Callable[[Any], Any]) -> Callable[[], Any]:
    """The ``main`` of a Hydra entry script ``src/<prog>.py``: the one preamble of all of them.

    * ``PROJECT_ROOT`` (what ``${paths.root_dir}`` resolves, ``conf/paths/default.yaml``) is
      the repository holding ``script``, and the project's resolvers are registered
      (``resume_dir``), before Hydra composes ``conf/<config_name>.yaml``;
    * ``work(cfg)`` runs inside :func:`user_errors` with the job's output directory and
      ``paths.log_dir``: a project error is one line and exit status 2, a failed run's
      directory is moved aside;
    * its value is returned (``src/train.py``'s metric for a sweeper).

    The job's name (its log file ``<name>.log``) is the config's ``hydra.job.name``.

    Usage (the whole of an entry script)::

        def work(cfg):
            from spec2shape.evaluate import evaluate
            evaluate(cfg)

        main = hydra_task(__file__, "eval", work)
        if __name__ == "__main__":
            main()
    """
    import hydra

    from spec2shape.config import register_resolvers

    root = Path(script).resolve().parents[1]
    os.environ.setdefault("PROJECT_ROOT", str(root))
    register_resolvers()
    prog = Path(script).stem

    def task(cfg):
        from hydra.core.hydra_config import HydraConfig

        output_dir = HydraConfig.get().runtime.output_dir
        with user_errors(prog, output_dir=output_dir, log_dir=cfg.paths.log_dir):
            return work(cfg)

    return hydra.main(config_path=str(root / "conf"), config_name=config_name, version_base="1.3")(
        task
    )
