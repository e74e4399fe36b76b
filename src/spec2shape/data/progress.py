"""Remaining time of a long per-item job (a dataset's spectra), steady under bursts and load.

The job reports chunks: ``n`` items done in ``seconds`` of wall time. The time per item is
an exponential moving average over *items* (not over updates) with a half-life of
``halflife`` items: after a chunk of ``n`` items with mean time ``d`` per item,

    s ← βⁿ s + (1 − βⁿ) d,     w ← βⁿ w + (1 − βⁿ),     β = 2^(−1/halflife),

and the estimate is ``s / w`` (``w`` corrects the start from ``s = 0``, as Adam's bias
correction does), so the first chunk alone gives its own mean and a chunk of 16 items moves
a 200-item half-life average by 5 % of the way. Remaining time = estimate × items left.

Why not tqdm's own estimate: its ``smoothing`` averages the rate over *updates*; results of
a process pool arrive in bursts (a slow first item, then the rest of the chunk at once), so
the per-update rate jumps by orders of magnitude and the shown remaining time swung by 5×
(49 → 8 → 21 min on a 2,000-shape first use, issue 23). Over items, a burst weighs what its
items weigh, and a lasting change of speed (another job taking the cores) is followed within
a few half-lives. ``tests/test_progress.py`` drives it with synthetic duration sequences.
"""

from __future__ import annotations

import math

__all__ = ["RemainingTime", "format_duration"]


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"7.5 min"`` or ``"2.3 h"``; ``"?"`` before any estimate."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class RemainingTime:
    """Moving-average time per item and the remaining time of ``total`` items.

    Parameters
    ----------
    total : int
        Items of the whole job (those still to do when it starts).
    halflife : float
        Items after which a chunk's weight in the average has halved.
    """

    def __init__(self, total: int, halflife: float = 200.0):
        if halflife <= 0:
            raise ValueError(f"halflife must be > 0 items, got {halflife}.")
        self.total = int(total)
        self.done = 0
        self._beta = 2.0 ** (-1.0 / float(halflife))
        self._sum = 0.0
        self._weight = 0.0

    def update(self, n: int, seconds: float) -> None:
        """Record ``n`` items finished in ``seconds`` of wall time (a chunk)."""
        if n <= 0:
            return
        decay = self._beta**n
        self._sum = decay * self._sum + (1.0 - decay) * (float(seconds) / n)
        self._weight = decay * self._weight + (1.0 - decay)
        self.done += int(n)

    @property
    def seconds_per_item(self) -> float:
        """The moving average (s); NaN before the first chunk."""
        return self._sum / self._weight if self._weight > 0 else float("nan")

    @property
    def remaining(self) -> float:
        """Estimated seconds left for the items not yet done; NaN before the first chunk."""
        return self.seconds_per_item * max(self.total - self.done, 0)

    def __str__(self) -> str:
        return f"{format_duration(self.remaining)} left"
