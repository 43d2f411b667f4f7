"""The summary's figures against closed forms: a settling time is where the sampled error's
Hermite interpolant leaves its band for the last time, a peak the interpolant's maximum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.summary import _cubic, _refine_root, peak, settling_time


def test_a_settling_time_is_the_crossing_of_the_band() -> None:
    """err = A exp(-t / tau), sampled every 0.2 ms with its exact derivative: the Hermite
    interpolant is accurate to h^4, so the crossing of the band is tau ln(A / band) within
    1e-12 s."""
    tau, amplitude, band = 0.05, 0.01, 2e-5
    t = np.arange(0.0, 0.4 + 1e-12, 2e-4)
    err = amplitude * np.exp(-t / tau)
    assert settling_time(t, err, -err / tau, band) == pytest.approx(
        tau * math.log(amplitude / band), abs=1e-12
    )
    # the sign of the error does not matter; within the band throughout is 0, never is nan
    assert settling_time(t, -err, err / tau, band) == settling_time(t, err, -err / tau, band)
    assert settling_time(t, err, -err / tau, 1.0) == 0.0
    assert math.isnan(settling_time(t, err, -err / tau, 1e-12))


@pytest.mark.parametrize("seed", range(20))
def test_the_root_is_where_the_interpolant_changes_sign(seed: int) -> None:
    """On random cubics with a sign change between the samples: the interpolant changes sign
    at the root found (1e-12 of the interval either side), and where it has one root there,
    the root is the one bisection to the end finds, to the float's resolution."""
    rng = np.random.default_rng(seed)
    t = np.array([0.1, 0.1 + 2e-4])
    f = np.array([rng.uniform(1e-9, 1.0), -rng.uniform(0.0, 1.0)])
    df = rng.uniform(-1.0, 1.0, 2) / 2e-4
    h, a3, a2, a1, a0 = _cubic(t, f, df, 0)

    def p(s: float) -> float:
        return ((a3 * s + a2) * s + a1) * s + a0

    s = (_refine_root(t, f, df, 0) - float(t[0])) / h
    assert p(s - 1e-12) > 0 >= p(s + 1e-12) or p(s) == 0.0
    grid = np.linspace(0.0, 1.0, 10_001)
    if np.count_nonzero(np.diff(np.sign([p(x) for x in grid]))) == 1:  # one root
        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if p(mid) > 0 else (lo, mid)
        assert s == pytest.approx(lo, abs=1e-12)


def test_a_peak_is_the_interpolants_maximum() -> None:
    """f = sin(w t) sampled coarsely with its derivative: the peak is 1 at pi / (2 w), found
    between the samples, to the interpolant's accuracy."""
    w = 2 * math.pi * 3.0
    t = np.arange(0.0, 0.2, 1e-3)
    value, when = peak(t, np.sin(w * t), w * np.cos(w * t))
    assert value == pytest.approx(1.0, abs=(1e-3 * w) ** 4 / 384)  # the interpolant's error
    assert when == pytest.approx(math.pi / (2 * w), abs=1e-7)
    assert value > np.sin(w * t).max()  # not at a sample
