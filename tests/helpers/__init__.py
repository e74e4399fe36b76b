"""Shared test helpers (imported as ``helpers.<module>``; fixtures built on them are in
``tests/conftest.py``): the analytic sphere spectrum (``spectra``), tiny models (``models``),
a tiny dataset file and its train config (``datasets``), a run directory as ``src/train.py``
leaves it (``runs``), a toy SMAL model (``smal``)."""
