"""Applications over a trained :class:`~spec2shape.models.spectral_ae.SpectralAutoencoder`.

One module per application, each a plain function over a loaded model and arrays (see
:func:`spec2shape.runs.run.open_run`), testable without Hydra; ``src/apply.py`` is
their command-line front end. :mod:`.editing` edits eigenvalue bands (spectrum editing,
the explorer's sliders).
"""
