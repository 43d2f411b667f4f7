"""Headline figures of a run (the `summary.json` contents), computed from a `Trajectory`.

`Summary` is their declaration: every consumer (the command line, sweeps, studies, the
recording) reads its typed fields, and `summary.json` is its encoding (NaN, an undefined figure,
as null). The MuJoCo twin's own figures (`TwinFigures`) are absent on the analytic plant.

Crossing times and the peak buckle are refined between samples with cubic Hermite
interpolation (the trajectory holds each signal's derivative), so the figures converge with
the integrator at its own order instead of being limited by the sampling grid.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec
import numpy as np
from numpy.typing import NDArray

from twin.core.model import DELTA, PHI1, PHI2, TH1, TH2
from twin.core.schema import Table, convert, nulls_as_nan
from twin.records.trajectory import Trajectory, TwinRecord

FloatArray = NDArray[np.float64]

#: Settling band: 2 % of the initial error (of the reference step for delta).
SETTLING_FRACTION = 0.02
#: delta below this is a stretched sheet (the paper: "any negative value for delta will mark
#: or break the paper"); 1 nm keeps integration round-off from counting as stretch.
STRETCH_THRESHOLD_M = -1e-9
#: The twin's strips cannot stretch, and its delta, measured from the sheet's shape, has a
#: floor: a sheet pulled flat between sliding nips reads -1.0 nm at its lowest, a flat sheet
#: fed straight +2 to +4 nm (measured on the paper scenario). Below this it is stretched.
TWIN_STRETCH_THRESHOLD_M = -10e-9
#: The twin's run is not valid when a nip slides (traction on its cone) for more than this
#: fraction of the samples: the paper's no-slip model is then not what ran.
SLIDING_LIMIT = 0.05
#: ... or when a nip loses contact with the sheet for more than this fraction of the samples.
LOST_CONTACT_LIMIT = 0.0
#: A wheel steered past this is physically meaningless: its contact would have to run
#: backwards along the sheet.
STEER_LIMIT_RAD = math.pi / 2.0
OUTPUT_NAMES = ("x", "y", "phi", "delta")


def _cubic(t: FloatArray, f: FloatArray, df: FloatArray, i: int) -> tuple[float, ...]:
    """(h, a3, a2, a1, a0): the cubic Hermite interpolant of f on [t[i], t[i+1]] as a
    polynomial in the normalised position s in [0, 1] (plain floats: no numpy per call)."""
    h = float(t[i + 1] - t[i])
    f0, f1, d0, d1 = float(f[i]), float(f[i + 1]), float(df[i]) * h, float(df[i + 1]) * h
    return h, 2 * f0 + d0 - 2 * f1 + d1, -3 * f0 - 2 * d0 + 3 * f1 - d1, d0, f0


def _refine_root(t: FloatArray, f: FloatArray, df: FloatArray, i: int) -> float:
    """The root of the Hermite interpolant of f on [t[i], t[i+1]] (f[i] and f[i+1] of
    opposite signs, or f[i+1] zero): regula falsi with the Illinois rule, which keeps the
    bracket and converges superlinearly (5-8 steps to the float's resolution, where
    bisection takes 53)."""
    h, a3, a2, a1, a0 = _cubic(t, f, df, i)
    lo, hi, f_lo, f_hi = 0.0, 1.0, a0, a3 + a2 + a1 + a0
    s, last = 1.0, 0
    for _ in range(100):
        if f_hi == f_lo:
            break
        s = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not lo < s < hi:  # no float strictly inside: the bracket is as small as it gets
            s = lo if abs(f_lo) < abs(f_hi) else hi
            break
        f_s = ((a3 * s + a2) * s + a1) * s + a0
        if f_s == 0.0:
            break
        if (f_s > 0) == (f_lo > 0):
            lo, f_lo = s, f_s
            if last == -1:
                f_hi *= 0.5  # the same end kept twice: halve its weight (Illinois)
            last = -1
        else:
            hi, f_hi = s, f_s
            if last == 1:
                f_lo *= 0.5
            last = 1
    return float(t[i]) + s * h


def settling_time(t: FloatArray, err: FloatArray, err_dot: FloatArray, band: float) -> float:
    """The time after which |err| stays within band; 0 if always within, nan if never."""
    excess = np.abs(err) - band
    outside = np.flatnonzero(excess > 0.0)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == len(t) - 1:
        return math.nan  # still outside at the end of the run
    g = excess
    dg = np.sign(err) * err_dot
    return _refine_root(t, g, dg, last)


def peak(t: FloatArray, f: FloatArray, df: FloatArray) -> tuple[float, float]:
    """(max f, time of max): the largest sample, or the maximum of the Hermite interpolant
    on an interval beside it (where its derivative, a quadratic, vanishes)."""
    i = int(np.argmax(f))
    best_t, best_f = float(t[i]), float(f[i])
    for j in (i - 1, i):
        if 0 <= j < len(t) - 1:
            h, a3, a2, a1, a0 = _cubic(t, f, df, j)
            for s in _quadratic_roots(3 * a3, 2 * a2, a1):
                value = ((a3 * s + a2) * s + a1) * s + a0
                if 0.0 < s < 1.0 and value > best_f:
                    best_f, best_t = value, float(t[j]) + s * h
    return best_f, best_t


def _quadratic_roots(a: float, b: float, c: float) -> list[float]:
    """The real roots of a s^2 + b s + c (the stable form: no cancellation)."""
    if a == 0.0:
        return [] if b == 0.0 else [-c / b]
    disc = b * b - 4 * a * c
    if disc < 0.0:
        return []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    return [q / a] if q == 0.0 else [q / a, c / q]


class Buckle(Table, frozen=True):
    peak_m: float
    peak_time_s: float
    min_m: float  # after t = 0
    final_m: float
    stretched: bool


class PerOutput(Table, frozen=True):
    """Settling times (s) of x, y, phi, delta; None: still outside its band at the end."""

    x: float | None
    y: float | None
    phi: float | None
    delta: float | None


class Pose(Table, frozen=True):
    """One figure per output, in SI."""

    x_m: float
    y_m: float
    phi_rad: float
    delta_m: float

    @classmethod
    def of(cls, values: FloatArray) -> Pose:
        return cls(x_m=float(values[0]), y_m=float(values[1]),
                   phi_rad=float(values[2]), delta_m=float(values[3]))  # fmt: skip


class Estimation(Table, frozen=True):
    """How far the controller's observation was from the truth over the run, with `[sensing]`
    (the observer's estimate less the plant's p; zero under the truth observer)."""

    max_abs_error: Pose
    rms_error: Pose


def estimation(trajectory: Trajectory) -> Estimation | None:
    """The estimate's errors of x, y, phi and delta; None without sensing."""
    if trajectory.estimate_p is None or len(trajectory) == 0:
        return None
    err = trajectory.estimate_p[:, :4] - trajectory.p[:, :4]
    return Estimation(max_abs_error=Pose.of(np.abs(err).max(axis=0)),
                      rms_error=Pose.of(np.sqrt(np.mean(err**2, axis=0))))  # fmt: skip


class Outputs(Table, frozen=True):
    """A figure of the registered outputs and the buckle, in SI."""

    x_m: float
    phi_rad: float
    delta_m: float


class Late(Table, frozen=True):
    """The last part of the run (`[summary] late_fraction`): whether the outputs have settled
    there, or still move (a limit cycle shows as a peak-to-peak that does not shrink)."""

    window_s: tuple[float, float]
    peak_to_peak: Outputs  # max - min of x, phi, delta over the window
    max_abs_error: Outputs  # max |actual - reference| over the window


class Range(Table, frozen=True):
    min: float
    max: float


class WheelRange(Table, frozen=True):
    """Per wheel (1, 2)."""

    min: tuple[float, float]
    max: tuple[float, float]


class Figures(Table, frozen=True):
    """The figures every plant reports."""

    buckle: Buckle
    settling_time_s: PerOutput
    final_error: Pose
    late: Late
    steer_peak_rad: tuple[float, float]
    wheel_speed_rad_s: WheelRange
    valid: bool
    warnings: tuple[str, ...]


class NipSlip(Table, frozen=True):
    """Slip of one nip, measured at its contact point."""

    max_speed_m_s: float
    rms_speed_m_s: float
    max_along_m_s: float
    max_across_m_s: float
    max_ratio: float
    sliding_fraction: float
    lost_contact_fraction: float
    normal_force_n: Range
    traction_max_n: float


class TractionAtStart(Table, frozen=True):
    force_n: tuple[float, float]
    mu_n: float
    fraction_of_cone: float


class TwinFigures(Table, frozen=True):
    """The MuJoCo twin's own figures."""

    twin_warnings: tuple[str, ...]
    #: False when a nip slid or lost contact past its limit (SLIDING_LIMIT, LOST_CONTACT_LIMIT).
    twin_valid: bool
    slip: dict[str, NipSlip]  # "nip1", "nip2"
    traction_at_start: TractionAtStart
    model_divergence: Pose
    slip_reconstruction_residual: Pose
    constraint_residual_max_m_s: tuple[float, ...]
    buckle_height_peak_m: float
    creep: dict[str, Any]  # the creep law as the run applied it (`MujocoPlant.creep_report`)
    real_time_factor: float


class Verdict(Table, frozen=True):
    """A requirement judged on one run (`twin.records.requirements`)."""

    name: str
    metric: str
    value: bool | float | None
    bound: str  # the bounds, as stated ("|.| <= 2e-05")
    passed: bool
    reason: str  # why it failed ("" when it passed)


#: The fields of the summary only the MuJoCo twin produces.
TWIN_FIELDS = (
    "slip",
    "traction_at_start",
    "model_divergence",
    "slip_reconstruction_residual",
    "constraint_residual_max_m_s",
    "buckle_height_peak_m",
    "creep",
    "real_time_factor",
)


class Summary(Table, frozen=True, kw_only=True, omit_defaults=True):
    """`summary.json`: what ran, how far, and its figures. The twin's fields are None (and
    absent from the file) on the analytic plant."""

    scenario: str
    plant: str
    duration_s: float
    requested_duration_s: float
    completed: bool
    sheet: str | None
    error: str | None
    buckle_convention: str
    step_s: float | None
    buckle: Buckle
    settling_time_s: PerOutput
    final_error: Pose
    late: Late
    steer_peak_rad: tuple[float, float]
    wheel_speed_rad_s: WheelRange
    #: The larger of the two nips' sliding fractions (0 on the analytic plant: no-slip, or a
    #: creeping nip that stops the run when it reaches its cone).
    sliding_fraction: float
    slip: dict[str, NipSlip] | None = None
    traction_at_start: TractionAtStart | None = None
    model_divergence: Pose | None = None
    slip_reconstruction_residual: Pose | None = None
    constraint_residual_max_m_s: tuple[float, ...] | None = None
    buckle_height_peak_m: float | None = None
    creep: dict[str, Any] | None = None
    real_time_factor: float | None = None
    #: With `[sensing]`: the observer's estimate against the truth (`Estimation`).
    estimation: Estimation | None = None
    valid: bool
    warnings: tuple[str, ...]
    #: The scenario's requirements judged on this run (`twin.records.requirements`).
    requirements: tuple[Verdict, ...] = ()
    wall_time_s: float | None = None

    def encode(self) -> bytes:
        """The JSON of summary.json (keys in declaration order; NaN as null)."""
        return msgspec.json.format(msgspec.json.encode(self), indent=2) + b"\n"

    @classmethod
    def decode(cls, data: bytes | str | dict[str, Any]) -> Summary:
        """A summary read back (summary.json, a recording's metadata); a null figure reads as
        NaN. Raises `ConfigError` naming the field that does not fit."""
        raw = msgspec.json.decode(data) if isinstance(data, bytes | str) else data
        return convert(nulls_as_nan(raw, cls), cls, "summary")


def late_window(trajectory: Trajectory, fraction: float) -> Late:
    """Peak-to-peak and largest errors of x, phi and delta over the last `fraction` of the
    samples' time span (its start the first sample at or after t1 - fraction (t1 - t0))."""
    t = trajectory.time_s
    t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)
    start = t1 - fraction * (t1 - t0)
    keep = t >= start - 1e-12 * max(abs(t1), 1.0)
    cols = [0, 2, 3]  # x, phi, delta
    p, err = trajectory.p[keep][:, cols], trajectory.error[keep][:, cols]
    span = np.ptp(p, axis=0) if len(p) else np.full(3, math.nan)
    worst = np.abs(err).max(axis=0) if len(err) else np.full(3, math.nan)
    return Late(
        window_s=(float(t[keep][0]) if keep.any() else start, t1),
        peak_to_peak=Outputs(x_m=float(span[0]), phi_rad=float(span[1]), delta_m=float(span[2])),
        max_abs_error=Outputs(
            x_m=float(worst[0]), phi_rad=float(worst[1]), delta_m=float(worst[2])
        ),
    )


def summarise(trajectory: Trajectory, late_fraction: float = 0.25,
              stretch_threshold_m: float = STRETCH_THRESHOLD_M) -> Figures:  # fmt: skip
    """The figures every plant reports: buckle, settling, final errors, the late window,
    steering, speeds. `stretch_threshold_m`: the plant's (`TWIN_STRETCH_THRESHOLD_M` for the
    twin's measured delta)."""
    tr = trajectory
    t = tr.time_s
    delta, delta_dot = tr.p[:, DELTA], tr.pdot[:, DELTA]
    peak_m, peak_t = peak(t, delta, delta_dot)
    err = tr.error
    err_dot = tr.error_rate
    settling = {}
    for k, name in enumerate(OUTPUT_NAMES):
        if name == "delta":
            band = SETTLING_FRACTION * abs(tr.reference[0, DELTA] - tr.p[0, DELTA])
        else:
            band = SETTLING_FRACTION * abs(err[0, k])
        settling[name] = settling_time(t, err[:, k], err_dot[:, k], band)
    steer_peak = np.max(np.abs(tr.p[:, [PHI1, PHI2]]), axis=0)
    wheel_speed = tr.pdot[:, [TH1, TH2]]
    after_start = delta[1:] if len(delta) > 1 else delta
    warnings = []
    for k in range(2):
        if steer_peak[k] > STEER_LIMIT_RAD:
            first = float(t[np.argmax(np.abs(tr.p[:, PHI1 + k]) > STEER_LIMIT_RAD)])
            warnings.append(
                f"wheel {k + 1} steered past 90 deg (peak {math.degrees(steer_peak[k]):.1f} deg, "
                f"first at t = {first:.4g} s): physically meaningless, its contact point would "
                f"have to run backwards"
            )
    stretched = bool(np.min(delta) < stretch_threshold_m)
    if stretched:
        warnings.append(f"the sheet was stretched: min delta = {np.min(delta):.3g} m")
    return Figures(
        buckle=Buckle(
            peak_m=peak_m,
            peak_time_s=peak_t,
            min_m=float(np.min(after_start)),
            final_m=float(delta[-1]),
            stretched=stretched,
        ),
        settling_time_s=PerOutput(**{k: None if math.isnan(v) else v for k, v in settling.items()}),
        final_error=Pose.of(err[-1]),
        late=late_window(tr, late_fraction),
        steer_peak_rad=(float(steer_peak[0]), float(steer_peak[1])),
        wheel_speed_rad_s=WheelRange(
            min=tuple(float(v) for v in wheel_speed.min(axis=0)),  # type: ignore[arg-type]
            max=tuple(float(v) for v in wheel_speed.max(axis=0)),  # type: ignore[arg-type]
        ),
        valid=not any(s > STEER_LIMIT_RAD for s in steer_peak) and not stretched,
        warnings=tuple(warnings),
    )


def summarise_twin(trajectory: Trajectory, twin: TwinRecord, mu_n: float) -> TwinFigures:
    """The MuJoCo twin's extra figures: slip per nip (at the contact point), traction against
    the cone mu N, model divergence and its reconstruction from the measured slip, creep law,
    real-time factor."""
    speed = np.hypot(twin.slip_along_m_s, twin.slip_across_m_s)  # (n, 2)
    slip = {}
    for k in range(2):
        slip[f"nip{k + 1}"] = NipSlip(
            max_speed_m_s=float(speed[:, k].max()),
            rms_speed_m_s=float(np.sqrt(np.mean(speed[:, k] ** 2))),
            max_along_m_s=float(np.abs(twin.slip_along_m_s[:, k]).max()),
            max_across_m_s=float(np.abs(twin.slip_across_m_s[:, k]).max()),
            max_ratio=float(twin.slip_ratio[:, k].max()),
            sliding_fraction=float(twin.sliding[:, k].mean()),
            lost_contact_fraction=float(twin.lost_contact[:, k].mean()),
            normal_force_n=Range(
                min=float(twin.normal_force_n[:, k].min()),
                max=float(twin.normal_force_n[:, k].max()),
            ),
            traction_max_n=float(twin.friction_force_n[:, k].max()),
        )
    start = twin.friction_force_n[0]
    warnings = []
    if start.max() > 0.8 * mu_n:
        warnings.append(
            f"the initial buckle pushes the nips with {start.max():.3g} N, "
            f"{start.max() / mu_n:.0%} of the cone mu N = {mu_n:.3g} N: the run does not start "
            "sticking (raise the nip force or the initial buckle, models/README.md)"
        )
    valid = True
    for name, nip in slip.items():
        if nip.sliding_fraction > SLIDING_LIMIT:
            valid = False
            warnings.append(
                f"{name} slid {nip.sliding_fraction:.1%} of the run (more than "
                f"{SLIDING_LIMIT:.0%}): its traction sat on the cone mu N = {mu_n:.3g} N, the "
                f"no-slip model is not what ran"
            )
        if nip.lost_contact_fraction > LOST_CONTACT_LIMIT:
            valid = False
            warnings.append(
                f"{name} lost contact with the sheet {nip.lost_contact_fraction:.1%} of the run"
            )
    return TwinFigures(
        twin_warnings=tuple(warnings),
        twin_valid=valid,
        slip=slip,
        traction_at_start=TractionAtStart(
            force_n=(float(start[0]), float(start[1])),
            mu_n=mu_n,
            fraction_of_cone=float(start.max() / mu_n),
        ),
        model_divergence=Pose.of(np.abs(trajectory.p[:, :4] - twin.analytic_p).max(axis=0)),
        slip_reconstruction_residual=Pose.of(
            np.abs(trajectory.p[:, :4] - twin.reconstruction_p).max(axis=0)
        ),
        constraint_residual_max_m_s=tuple(
            float(v) for v in np.abs(twin.constraint_residual).max(0)
        ),
        buckle_height_peak_m=float(twin.buckle_height_m.max()),
        creep=twin.creep,
        real_time_factor=twin.real_time_factor,
    )
