"""The summary's figures against closed forms: a settling time is where the sampled error's
Hermite interpolant leaves its band for the last time, a peak the interpolant's maximum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.records.summary import (
    TWIN_STRETCH_THRESHOLD_M,
    _cubic,
    _refine_root,
    peak,
    settling_time,
    summarise,
)
from twin.records.trajectory import Trajectory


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


def _trajectory(t: np.ndarray, x: np.ndarray, delta: np.ndarray) -> Trajectory:
    """x and delta over t (the rest zero), against the reference x_d = 0, delta_d = 5 um."""
    n = len(t)
    p, pdot = np.zeros((n, 8)), np.zeros((n, 8))
    p[:, 0], p[:, 3] = x, delta
    p[:, 4:6] = 1.0  # the wheels roll
    reference = np.zeros((n, 4))
    reference[:, 3] = 5e-6
    return Trajectory(time_s=t, p=p, pdot=pdot, u=np.zeros((n, 4)), reference=reference,
                      reference_rate=np.zeros((n, 4)))  # fmt: skip


def test_the_late_window_sees_a_limit_cycle_the_last_sample_hides() -> None:
    """delta = 5 um + 1.15 um sin(2 pi 50 t) (a limit cycle) ending at a zero crossing: the
    final error is 0, the late window over [0.3, 0.4] s has its 2.3 um peak to peak and
    1.15 um largest error; x decays as 1 mm exp(-t / 20 ms): its peak to peak in the window is
    x(0.3) - x(0.4), the largest error x(0.3)."""
    t = np.arange(0.0, 0.4 + 1e-12, 2e-4)
    x = 1e-3 * np.exp(-t / 0.02)
    delta = 5e-6 + 1.15e-6 * np.sin(2 * math.pi * 50.0 * t)
    s = summarise(_trajectory(t, x, delta))
    assert abs(s.final_error.delta_m) < 1e-15
    assert s.late.window_s == pytest.approx((0.3, 0.4), abs=1e-12)
    assert s.late.peak_to_peak.delta_m == pytest.approx(2.3e-6, rel=1e-6)
    assert s.late.max_abs_error.delta_m == pytest.approx(1.15e-6, rel=1e-6)
    assert s.late.peak_to_peak.x_m == pytest.approx(x[t >= 0.3][0] - x[-1], rel=1e-12)
    assert s.late.max_abs_error.x_m == pytest.approx(x[t >= 0.3][0], rel=1e-12)
    assert s.late.peak_to_peak.phi_rad == 0.0
    # The window is a scenario key: the last 10 % is [0.36, 0.4].
    assert summarise(_trajectory(t, x, delta), late_fraction=0.1).late.window_s[0] == (
        pytest.approx(0.36, abs=1e-12)
    )


def test_stretched_is_below_the_plants_floor() -> None:
    """The analytic plant's delta is stretched below -1 nm; the twin's below its measured
    floor, -10 nm (a sheet pulled flat between sliding nips reads -1 nm there)."""
    t = np.arange(0.0, 0.01, 2e-4)
    delta = np.where(t > 0.005, -2e-9, 5e-6)
    assert summarise(_trajectory(t, 0 * t, delta)).buckle.stretched
    twin = summarise(_trajectory(t, 0 * t, delta), stretch_threshold_m=TWIN_STRETCH_THRESHOLD_M)
    assert not twin.buckle.stretched
    assert summarise(_trajectory(t, 0 * t, delta - 2e-8),
                     stretch_threshold_m=TWIN_STRETCH_THRESHOLD_M).buckle.stretched  # fmt: skip
