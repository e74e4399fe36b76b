"""The spectra's remaining-time estimate on synthetic duration sequences (no timing)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spec2shape.data.progress import RemainingTime, format_duration


def _predicted_totals(chunk_seconds, chunk, total, estimator):
    """Elapsed + remaining after each chunk: what the user reads as 'the job will take'."""
    out, elapsed = [], 0.0
    for seconds in chunk_seconds:
        estimator.update(chunk, seconds)
        elapsed += seconds
        out.append(elapsed + estimator.remaining)
    return np.array(out)


def test_first_chunk_is_its_own_mean_and_the_average_is_exact_by_hand():
    eta = RemainingTime(total=100, halflife=10)
    assert math.isnan(eta.remaining) and str(eta) == "? left"
    eta.update(4, 8.0)  # 2 s per item: bias-corrected, not 2·(1−β⁴)
    assert eta.seconds_per_item == pytest.approx(2.0)
    assert eta.remaining == pytest.approx(96 * 2.0)
    eta.update(10, 40.0)  # 4 s per item over one half-life: weights (1−½)·β⁴ vs ½ by hand
    beta = 2 ** (-1 / 10)
    w_old, w_new = (1 - beta**4) * 0.5, 0.5
    want = (w_old * 2.0 + w_new * 4.0) / (w_old + w_new)
    assert eta.seconds_per_item == pytest.approx(want)
    assert eta.remaining == pytest.approx(86 * want)


def test_bursty_chunks_do_not_swing_the_estimate():
    """A pool's chunks: per-item times that vary 10× from chunk to chunk around 0.5 s.

    The naive estimate (the last chunk's rate) swings by far more than 5× — the issue's
    49 → 8 → 21 min — while the moving average over items stays within ±25 % of the truth
    once 5 % of the job is done."""
    rng = np.random.default_rng(0)
    chunk, n_chunks = 16, 125  # 2,000 items
    per_item = 0.5 * np.exp(rng.uniform(np.log(0.3), np.log(3.0), n_chunks))
    seconds = chunk * per_item
    truth = seconds.sum()
    totals = _predicted_totals(seconds, chunk, chunk * n_chunks, RemainingTime(chunk * n_chunks))
    settled = totals[int(0.05 * n_chunks) :]
    assert settled.max() / settled.min() < 1.6
    assert np.all(np.abs(settled / truth - 1) < 0.25)
    naive = np.cumsum(seconds) + per_item * (chunk * n_chunks - chunk * np.arange(1, n_chunks + 1))
    assert naive[:-10].max() / naive[:-10].min() > 5  # what the estimator replaces


def test_a_lasting_slowdown_is_followed_within_a_few_halflives():
    eta = RemainingTime(total=4000, halflife=200)
    for _ in range(50):
        eta.update(16, 16 * 0.25)  # 800 items at 0.25 s
    assert eta.seconds_per_item == pytest.approx(0.25)
    for _ in range(50):
        eta.update(16, 16 * 1.0)  # another job takes the cores: 1 s per item
    # 800 items = 4 half-lives later: within 1/16 of the step from 0.25 to 1.
    assert 1.0 - 0.75 / 16 - 1e-9 <= eta.seconds_per_item < 1.0
    assert eta.remaining == pytest.approx(2400 * eta.seconds_per_item)


def test_bad_halflife_and_formatting():
    with pytest.raises(ValueError, match="halflife"):
        RemainingTime(10, halflife=0)
    assert [format_duration(s) for s in (42, 450, 9000)] == ["42 s", "7.5 min", "2.5 h"]
