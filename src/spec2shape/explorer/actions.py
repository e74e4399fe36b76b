"""Page actions of the explorer that run an application over the current inputs.

An action is ``fn(session)`` (see :class:`~spec2shape.explorer.app.ExplorerApp`), listed in
``explore.actions`` of ``conf/explore.yaml`` and shown as a button under *Actions*.

:func:`style_transfer` is the paper's Eq. 8 on the page: the *pose* is the current input,
the *style* is the shape chosen under *Interpolation → to shape* (only its eigenvalues are
used, so it may be a loaded mesh of any connectivity). The result D(v*) becomes a new input,
selected, whose spectrum is recomputed with the dataset's FEM settings, so every edit and
interpolation of the page then works on it too.
"""

from __future__ import annotations

import logging

from spec2shape.apps import style_transfer as _eq8
from spec2shape.errors import InputError
from spec2shape.explorer.session import ExplorerSession, Shape

log = logging.getLogger(__name__)

__all__ = ["style_transfer"]


def style_transfer(
    session: ExplorerSession, w: float = 1.0, steps: int = 300, lr: float = 1e-2
) -> Shape:
    """Add (and select) the current input's pose with the interpolation target's style.

    Raises
    ------
    ValueError
        No style shape chosen, the current input is not in the training connectivity (E
        needs the template's vertices), or the model has no ρ.
    """
    style = session.shapes.get(session.edit.other) if session.edit.other else None
    if style is None:
        raise InputError(
            "style transfer: choose the style shape under Interpolation → 'to shape' first "
            "(the current input is the pose)."
        )
    pose = session.current
    if not pose.in_template or pose.faces is None:
        raise InputError(
            f"style transfer: the pose {pose.name!r} must be a mesh in the training "
            "connectivity (a test shape or a style-transfer result); pick one under Input."
        )
    result = _eq8.style_transfer(session.model, style.evals, pose.vertices, w=w, steps=steps, lr=lr)
    evals = session.settings.spectrum(result.vertices, pose.faces, session.k, source=pose.name)
    log.info("style transfer: pose %s, style %s (w=%g, %d steps)", pose.name, style.name, w, steps)
    shape = Shape(
        name=f"{pose.name} + style of {style.name}",
        vertices=result.vertices,
        faces=pose.faces,
        evals=evals,
        in_template=True,
    )
    return session.add_shape(shape)
