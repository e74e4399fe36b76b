"""One driver module per application of ``src/apply.py``: inputs → the application's plain
function → files (PLY, PNG panels, spectrum plots) and JSON numbers. ``apps.run`` dispatches.
"""
