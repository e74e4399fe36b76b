"""Hydra plumbing shared by the drivers (training, evaluation, applications, explorer).

Objects are built from ``_target_`` configs with :func:`hydra.utils.instantiate`, as in the
lightning-hydra-template; this module holds what every driver needs around that, so no
driver imports another for it: :func:`instantiate_collection`, and the one home of the
checks of config values, refused before any work starts with the key, the value found and
the fix: :func:`check_int` (integers in a range), :func:`check_float`, :func:`check_bool`,
:func:`check_interval` (a ``[min, max]`` pair) and the output locations
(:func:`check_output_dir`, :func:`check_output_file`: not a file where a folder is meant or
the reverse, and writable); :class:`PreflightChecks` runs the latter on a Hydra run's
directory (and :func:`check_accelerator`) before Hydra creates it.
"""

from __future__ import annotations

import logging
import math
import os
import pathlib
import sys
import tempfile
from collections.abc import Mapping
from typing import Any

import hydra.utils
from hydra.experimental.callback import Callback

from spec2shape.errors import ConfigError
from spec2shape.run_dir import RunDir

log = logging.getLogger(__name__)

__all__ = [
    "PreflightChecks",
    "check_accelerator",
    "check_bool",
    "check_bool_options",
    "check_float",
    "check_host",
    "check_int",
    "check_interval",
    "check_no_empty",
    "check_output_dir",
    "check_output_file",
    "check_run_options",
    "instantiate_collection",
    "register_resolvers",
    "resume_dir",
]


def resume_dir(ckpt_path: str | None, default: str) -> str:
    """The run directory of a resumed training run, else ``default``.

    ``ckpt_path=<run>/checkpoints/<x>.ckpt`` of a run written by ``src/train.py`` gives
    ``<run>`` (:meth:`spec2shape.run_dir.RunDir.of`, the one rule), so resuming continues its
    checkpoints, log and TensorBoard run; any other checkpoint (moved, foreign, not in a
    run's ``checkpoints/``) starts a fresh directory. Registered as the ``resume_dir``
    resolver (``conf/train.yaml``, ``hydra.run.dir``).
    """
    if ckpt_path:
        run = RunDir.of(str(ckpt_path))
        if run is not None and run.holds_checkpoint(str(ckpt_path)):
            return str(run.root)
    return default


def register_resolvers() -> None:
    """Register the project's OmegaConf resolvers (before Hydra composes a config)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("resume_dir"):
        OmegaConf.register_new_resolver("resume_dir", resume_dir)


def check_int(
    value: Any,
    key: str,
    *,
    minimum: int | None = 1,
    maximum: int | None = None,
    fix: str = "",
) -> int:
    """``value`` as an int in ``[minimum, maximum]``, else a :class:`ConfigError` naming ``key``.

    Accepts ints and integral strings/floats (``"30"``, ``30.0``: command-line values);
    refuses booleans, fractions and text (``"abc"``).

    Parameters
    ----------
    value : object
        The config value.
    key : str
        Its dotted config key (``trainer.max_epochs``), or CLI flag (``--k``).
    minimum, maximum : int or None
        Inclusive bounds (None: unbounded).
    fix : str
        Appended to the message (what to pass instead).
    """
    fix = fix[:1].upper() + fix[1:]
    number = _as_number(value)
    if number is None or not number.is_integer():
        raise ConfigError(
            f"{key}={value!r}: expected an integer{_range(minimum, maximum)}. {fix}".rstrip()
        )
    number = int(number)
    if (minimum is not None and number < minimum) or (maximum is not None and number > maximum):
        raise ConfigError(
            f"{key}={value!r} is out of range: expected an integer{_range(minimum, maximum)}. "
            f"{fix}".rstrip()
        )
    return number


def _as_number(value: Any) -> float | None:
    """``value`` as a float (ints, numeric strings and floats: command-line values); None for
    booleans and anything that is not a number (``"abc"``)."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _range(minimum: int | None, maximum: int | None) -> str:
    if minimum is not None and maximum is not None:
        return f" in {minimum}..{maximum}"
    if minimum is not None:
        return f" >= {minimum}"
    return f" <= {maximum}" if maximum is not None else ""


def check_float(
    value: Any,
    key: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    fix: str = "",
) -> float:
    """``value`` as a finite float in ``[minimum, maximum]`` (``(minimum, …`` with
    ``exclusive_minimum``), else a :class:`ConfigError` naming ``key``; refuses booleans
    and text (``"abc"``)."""
    fix = fix[:1].upper() + fix[1:]
    low = (
        "" if minimum is None else (f" > {minimum:g}" if exclusive_minimum else f" >= {minimum:g}")
    )
    high = "" if maximum is None else f" <= {maximum:g}"
    expected = f"a number{low}{' and' if low and high else ''}{high}"
    number = _as_number(value)
    if number is None or not math.isfinite(number):
        raise ConfigError(f"{key}={value!r}: expected {expected}. {fix}".rstrip())
    too_low = minimum is not None and (number <= minimum if exclusive_minimum else number < minimum)
    if too_low or (maximum is not None and number > maximum):
        raise ConfigError(f"{key}={value!r} is out of range: expected {expected}. {fix}".rstrip())
    return number


def check_bool(value: Any, key: str, *, fix: str = "") -> bool:
    """``value`` if it is a bool, else a :class:`ConfigError` naming ``key``.

    Hydra parses ``true``/``false`` into booleans; anything else that reaches a boolean
    option (``maybe``, ``yes``, ``1``) is refused rather than taken for its truthiness.
    """
    if isinstance(value, bool):
        return value
    fix = fix or f"pass {key}=true or {key}=false."
    raise ConfigError(
        f"{key}={value!r}: expected a boolean (true or false). {fix[:1].upper()}{fix[1:]}"
    )


_BOOL_ANNOTATIONS = {
    "bool",
    "Optional[bool]",
    "bool | None",
    "None | bool",
    "typing.Optional[bool]",
}


def check_bool_options(node: Any, key: str) -> None:
    """Refuse a non-boolean value of every option of ``node`` (a ``_target_`` config) whose
    parameter in the target's signature is annotated ``bool`` (or ``bool | None``), naming
    ``<key>.<option>`` (:func:`check_bool`); ``None`` passes. Nested ``_target_`` options
    (``data.prepare.options``) are checked the same way."""
    import inspect

    target = node.get("_target_") if isinstance(node, Mapping) else None
    if not target:
        return
    for name in node:
        try:
            value = node.get(name)
        except Exception:  # an interpolation that does not resolve: reported elsewhere
            continue
        if isinstance(value, Mapping) and value.get("_target_"):
            check_bool_options(value, f"{key}.{name}")
    try:
        params = inspect.signature(hydra.utils.get_class(str(target))).parameters
    except Exception:  # not importable / not a class: the instantiation reports it
        return
    for name, param in params.items():
        annotation = param.annotation
        text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
        if annotation is not inspect.Parameter.empty and not isinstance(annotation, (str, type)):
            text = str(annotation).replace("typing.", "")
        if text.replace("typing.", "") not in _BOOL_ANNOTATIONS or name not in node:
            continue
        try:
            value = node.get(name)
        except Exception:  # an interpolation that does not resolve: reported elsewhere
            continue
        if value is not None:
            check_bool(value, f"{key}.{name}")


def check_accelerator(trainer: Any, key: str = "trainer.accelerator") -> None:
    """Refuse ``trainer.accelerator=gpu|cuda`` on a machine without a CUDA GPU, with the fix."""
    accelerator = str(trainer.get("accelerator", "")).lower() if trainer else ""
    if accelerator not in ("gpu", "cuda"):
        return
    import torch

    if not torch.cuda.is_available():
        raise ConfigError(
            f"{key}={accelerator} but this machine has no usable CUDA GPU "
            "(torch.cuda.is_available() is False); run on the CPU with trainer=cpu (or "
            f"{key}=cpu)."
        )


def check_interval(value: Any, key: str, *, minimum: float | None = None) -> tuple[float, float]:
    """``value`` as a ``(low, high)`` pair of numbers with ``low < high`` (and
    ``low >= minimum``), else a :class:`ConfigError` naming ``key``."""
    pair = None if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") else list(value)
    if pair is None or len(pair) != 2:
        raise ConfigError(f"{key}={value!r}: expected a pair [min,max], e.g. {key}=[0.5,1.5].")
    low, high = (check_float(v, key, minimum=minimum) for v in pair)
    if low > high:
        raise ConfigError(
            f"{key}=[{pair[0]},{pair[1]}]: the minimum {low:g} is above the maximum {high:g}; "
            f"pass them in order, {key}=[{high:g},{low:g}]."
        )
    if low == high:
        raise ConfigError(
            f"{key}=[{pair[0]},{pair[1]}]: the minimum equals the maximum (an empty range); "
            f"pass [min,max] with min < max, e.g. {key}=[0.5,1.5]."
        )
    return low, high


def check_no_empty(node: Any, key: str) -> None:
    """Refuse options of ``node`` given as the empty string (``app.input=`` on the command
    line), naming ``<key>.<option>``, before anything reads them as a path (``.``)."""
    for name in list(node.keys()) if isinstance(node, Mapping) else []:
        try:
            value = node.get(name)
        except Exception:  # an interpolation that does not resolve: reported elsewhere
            continue
        if isinstance(value, str) and not value.strip():
            raise ConfigError(
                f"{key}.{name} is empty; pass a value (an input is a mesh, point-cloud or "
                f"eigenvalue file, or test:<i> for the i-th test shape, e.g. {key}.{name}=test:0), "
                f"or leave {key}.{name}= out for its default."
            )


def check_host(host: Any, key: str = "explore.host") -> str:
    """``host`` if it resolves to an address to serve on, else a :class:`ConfigError` (an
    unresolvable name or an address like ``999.1.1.1`` would make the server hang silently)."""
    import socket

    text = str(host or "").strip()
    if not text:
        raise ConfigError(f"{key} is empty; pass {key}=localhost (this machine only) or 0.0.0.0.")
    fix = (
        f"pass {key}=localhost (this machine only), {key}=0.0.0.0 (every interface) or one of "
        "this machine's addresses."
    )
    try:
        infos = socket.getaddrinfo(text, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as err:
        raise ConfigError(
            f"{key}={text}: not an address or host name this machine can resolve ({err}); {fix}"
        ) from None
    errors = []
    for family, kind, proto, _, address in infos:  # can a server listen there?
        try:
            with socket.socket(family, kind, proto) as probe:
                probe.bind((address[0], 0, *address[2:]))
            return text
        except OSError as err:
            errors.append(err.strerror or str(err))
    raise ConfigError(
        f"{key}={text} resolves to {infos[0][4][0]}, which is not an address of this machine "
        f"({errors[0] if errors else 'no address'}); {fix}"
    )


def _writable_ancestor(path: pathlib.Path, key: str, what: str) -> None:
    """Refuse ``path`` (to be created as ``what``) when a parent is a file or unwritable."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(
            f"{key}={path}: {parent} is a file, so {what} cannot be created below it; "
            f"pass a path in a folder."
        )
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as err:
        raise ConfigError(
            f"{key}={path}: cannot write in {parent} ({err.strerror or err}); pass a "
            f"writable location for {what}."
        ) from None


def check_output_dir(path: Any, key: str) -> pathlib.Path:
    """``path`` as the :class:`~pathlib.Path` of an output folder that can be written.

    Refused (a :class:`ConfigError` naming ``key``) before any work: an existing file, a
    parent that is a file, a location where nothing can be written (read-only, ``/proc``).
    Nothing is created.
    """
    out = pathlib.Path(str(path)).expanduser()
    if out.exists() and not out.is_dir():
        raise ConfigError(
            f"{key}={out} is a file, not a folder; pass a folder to write into (it is created "
            "if missing)."
        )
    if out.is_dir():
        if not os.access(out, os.W_OK | os.X_OK):
            raise ConfigError(f"{key}={out}: the folder is not writable; pass a writable folder.")
        try:
            with tempfile.TemporaryFile(dir=out):
                pass
        except OSError as err:
            raise ConfigError(
                f"{key}={out}: cannot write in this folder ({err.strerror or err}); pass a "
                "writable folder."
            ) from None
        return out
    _writable_ancestor(out.absolute(), key, "the folder")
    return out


def check_output_file(path: Any, key: str) -> pathlib.Path:
    """``path`` as the :class:`~pathlib.Path` of an output file that can be written.

    Refused (a :class:`ConfigError` naming ``key``) before any work: an existing folder
    (not reported as missing), a parent that is a file, an unwritable location. Nothing is
    created.
    """
    out = pathlib.Path(str(path)).expanduser()
    if out.is_dir():
        raise ConfigError(
            f"{key}={out} is a folder, not a file; pass a file path such as {out / 'data.h5'}."
        )
    parent = out.absolute().parent
    if parent.is_dir():
        try:
            with tempfile.TemporaryFile(dir=parent):
                pass
        except OSError as err:
            raise ConfigError(
                f"{key}={out}: cannot write in {parent} ({err.strerror or err}); pass a "
                "writable location."
            ) from None
    else:
        _writable_ancestor(out.absolute(), key, "the file")
    return out


def check_run_options(cfg: Any) -> None:
    """The run-level integers of every Hydra script: ``seed`` (0..2³²-1, or null) and
    ``num_threads`` (>= 1, or null), where the config has them (:func:`check_int`)."""
    seed = cfg.get("seed") if isinstance(cfg, Mapping) else None
    if seed is not None:
        check_int(seed, "seed", minimum=0, maximum=2**32 - 1, fix="or seed=null (no seeding).")
    threads = cfg.get("num_threads") if isinstance(cfg, Mapping) else None
    if threads is not None:
        check_int(
            threads, "num_threads",
            fix="the torch CPU threads, e.g. num_threads=1, or num_threads=null (torch's default).",
        )  # fmt: skip


class PreflightChecks(Callback):
    """Hydra callback (``conf/hydra/default.yaml``) run before Hydra creates the run's
    directory: refuse a run directory that cannot be created (``paths.log_dir`` a file,
    read-only, under ``/proc``; :func:`check_output_dir`), ``trainer.accelerator=gpu``
    without a GPU (:func:`check_accelerator`), ``seed`` and ``num_threads``
    (:func:`check_run_options`), as one line ``<script>: error: …`` and exit
    status 2 like every project error (a traceback with ``HYDRA_FULL_ERROR=1`` /
    ``SPEC2SHAPE_DEBUG=1``)."""

    def on_run_start(self, config, **kwargs) -> None:
        self._check(config, "run")

    def on_multirun_start(self, config, **kwargs) -> None:
        self._check(config, "sweep")

    @staticmethod
    def _check(config, mode: str) -> None:
        from omegaconf import OmegaConf

        try:
            log_dir = OmegaConf.select(config, "paths.log_dir")
            run_dir = OmegaConf.select(config, f"hydra.{mode}.dir")
            if log_dir is not None and pathlib.Path(str(run_dir)).absolute().is_relative_to(
                pathlib.Path(str(log_dir)).absolute()
            ):
                check_output_dir(log_dir, "paths.log_dir")
            check_output_dir(run_dir, f"hydra.{mode}.dir")
            check_accelerator(OmegaConf.select(config, "trainer"))
            check_run_options(config)
        except ConfigError as err:
            debug = {os.environ.get("HYDRA_FULL_ERROR"), os.environ.get("SPEC2SHAPE_DEBUG")}
            if "1" in debug:
                raise
            print(f"{pathlib.Path(sys.argv[0]).stem}: error: {err}", file=sys.stderr, flush=True)
            raise SystemExit(2) from None


def instantiate_collection(cfg: Mapping | None, what: str) -> list[Any]:
    """Instantiate every entry with a ``_target_`` of a config mapping (callbacks, loggers).

    ``None`` or an empty mapping gives ``[]``; an entry without ``_target_`` is an error
    naming it.
    """
    if not cfg:
        return []
    objects = []
    for name, entry in cfg.items():
        if not isinstance(entry, Mapping) or "_target_" not in entry:
            raise ConfigError(
                f"{what}.{name}: expected a config with a _target_, got {entry!r}; check "
                f"conf/{what}/."
            )
        log.info("Instantiating %s <%s>", what, entry["_target_"])
        objects.append(hydra.utils.instantiate(entry))
    return objects


register_resolvers()  # so that every composition of conf/train.yaml resolves (tests included)
