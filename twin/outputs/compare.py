"""Regression against a baseline: two run directories of one scenario compared signal by
signal (`twin compare BASELINE CANDIDATE`).

The runs must share their time base (the same number of samples at the same times: the same
duration and control period); otherwise they are not comparable (`ConfigError`, exit 2).
Compared, each as the largest |candidate - baseline| over the run with the time it occurs:
x, y, delta (m, `atol_m`), phi and the wheels' angles th1, th2, phi1, phi2 (rad, `atol_rad`),
the wheels' rates (rad/s, `atol_rate`) and, when both runs are the twin's, the slip along and
across each nip (m/s, `atol_rate`). The twin is deterministic: two runs of one scenario and
version compare exactly equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.errors import ConfigError
from twin.core.schema import read_text
from twin.records.summary import Summary, Verdict

#: Default tolerances (docs/ci.md).
ATOL_M, ATOL_RAD, ATOL_RATE = 1e-9, 1e-9, 1e-6

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RunDir:
    path: Path
    summary: Summary
    time_s: FloatArray
    signals: dict[str, tuple[FloatArray, str]]  # name -> (values (n,), unit)


#: The files of a run's directory that `load_run` reads.
READS = ("summary.json", "trajectory.npz", "twin.npz")


def load_run(path: Path) -> RunDir:
    """A finished run's directory: its summary and the compared signals."""
    if not (path / "summary.json").is_file() or not (path / "trajectory.npz").is_file():
        raise ConfigError(
            f"{str(path)!r} is not a run's directory (no summary.json and trajectory.npz)"
        )
    summary = Summary.decode(read_text(path / "summary.json", "summary"))
    with np.load(path / "trajectory.npz") as tr:
        time_s, p, pdot = tr["time_s"], tr["p"], tr["pdot"]
    names = ("x", "y", "phi", "delta", "th1", "th2", "phi1", "phi2")
    units = ("m", "m", "rad", "m", "rad", "rad", "rad", "rad")
    signals = {n: (p[:, i], u) for i, (n, u) in enumerate(zip(names, units, strict=True))}
    for i, n in enumerate(("th1", "th2", "phi1", "phi2"), start=4):
        signals[f"{n}_dot"] = (pdot[:, i], "rad/s")
    if (path / "twin.npz").is_file():
        with np.load(path / "twin.npz") as twin:
            for k in range(2):
                signals[f"slip_along_nip{k + 1}"] = (twin["slip_along_m_s"][:, k], "m/s")
                signals[f"slip_across_nip{k + 1}"] = (twin["slip_across_m_s"][:, k], "m/s")
    return RunDir(path, summary, time_s, signals)


@dataclass(frozen=True)
class Difference:
    signal: str
    unit: str
    max_abs: float
    at_time_s: float
    tolerance: float

    @property
    def within(self) -> bool:
        return self.max_abs <= self.tolerance


def compare_runs(
    base: RunDir, cand: RunDir, atol_m: float = ATOL_M, atol_rad: float = ATOL_RAD,
    atol_rate: float = ATOL_RATE,
) -> tuple[list[Difference], list[str]]:  # fmt: skip
    """The differences of every signal both runs have, and warnings (different scenarios,
    plants or signals one run lacks)."""
    if len(base.time_s) != len(cand.time_s):
        raise ConfigError(
            f"the runs are not comparable: {len(base.time_s)} samples over "
            f"{base.time_s[-1]:.6g} s against {len(cand.time_s)} over {cand.time_s[-1]:.6g} s "
            f"(different durations or sample times)"
        )
    if not np.allclose(base.time_s, cand.time_s, rtol=0.0, atol=1e-12):
        worst = int(np.argmax(np.abs(base.time_s - cand.time_s)))
        raise ConfigError(
            f"the runs are not comparable: their sample times differ (sample {worst}: "
            f"{base.time_s[worst]:.9g} s against {cand.time_s[worst]:.9g} s)"
        )
    warnings = []
    if base.summary.scenario != cand.summary.scenario:
        warnings.append(
            f"the scenarios differ by name ({base.summary.scenario!r}, "
            f"{cand.summary.scenario!r}): compared as one scenario changed"
        )
    if base.summary.plant != cand.summary.plant:
        warnings.append(f"the plants differ ({base.summary.plant}, {cand.summary.plant})")
    only = sorted(set(base.signals) ^ set(cand.signals))
    if only:
        warnings.append(f"signals of one run only, not compared: {only}")
    tolerance = {"m": atol_m, "rad": atol_rad, "rad/s": atol_rate, "m/s": atol_rate}
    out = []
    for name, (values, unit) in base.signals.items():
        if name not in cand.signals:
            continue
        diff = np.abs(cand.signals[name][0] - values)
        diff = np.where(np.isnan(diff), np.inf, diff)  # nan on one side only is a difference
        both_nan = np.isnan(values) & np.isnan(cand.signals[name][0])
        diff[both_nan] = 0.0
        i = int(np.argmax(diff)) if diff.size else 0
        out.append(
            Difference(name, unit, float(diff[i]) if diff.size else 0.0,
                       float(base.time_s[i]) if diff.size else 0.0, tolerance[unit])
        )  # fmt: skip
    return out, warnings


def verdicts(differences: list[Difference]) -> tuple[Verdict, ...]:
    """The differences as JUnit-ready verdicts (one per signal)."""
    return tuple(
        Verdict(
            name=d.signal, metric=f"max |{d.signal} difference| [{d.unit}]", value=d.max_abs,
            bound=f"<= {d.tolerance:g} {d.unit}", passed=d.within,
            reason="" if d.within else (
                f"differs by {d.max_abs:.6g} {d.unit} at t = {d.at_time_s:.6g} s "
                f"(tolerance {d.tolerance:g})"
            ),
        )
        for d in differences
    )  # fmt: skip


def headline(summary: Summary) -> dict[str, str]:
    """The figures shown side by side."""

    def fmt(v: float | None, scale: float, unit: str) -> str:
        return "n/a" if v is None or not math.isfinite(v) else f"{v * scale:.4g} {unit}"

    fe = summary.final_error
    out = {
        "completed / valid": f"{summary.completed} / {summary.valid}",
        "peak buckle": fmt(summary.buckle.peak_m, 1e6, "um"),
        "final error x": fmt(fe.x_m, 1e6, "um"),
        "final error phi": fmt(fe.phi_rad, 1e3, "mrad"),
        "final error delta": fmt(fe.delta_m, 1e6, "um"),
        "stretched": str(summary.buckle.stretched),
    }
    if summary.slip is not None:
        out["sliding 1, 2"] = ", ".join(f"{n.sliding_fraction:.1%}" for n in summary.slip.values())
    return out


#: The panels of `figure`: the signals drawn together (one quantity, one unit each).
FIGURE_PANELS = (
    ("sheet position x, y, delta", ("x", "y", "delta"), "m"),
    ("sheet skew phi", ("phi",), "rad"),
    ("rolling angles th1, th2", ("th1", "th2"), "rad"),
    ("steering angles phi1, phi2", ("phi1", "phi2"), "rad"),
    ("wheel rates", ("th1_dot", "th2_dot", "phi1_dot", "phi2_dot"), "rad/s"),
    ("slip at the nips", ("slip_along_nip1", "slip_across_nip1", "slip_along_nip2",
                          "slip_across_nip2"), "m/s"),
)  # fmt: skip


def draw_figure(base: RunDir, cand: RunDir) -> Any:
    """Candidate - baseline over time: one panel per quantity (the sheet's skew apart from
    the wheels' angles, whose magnitude would hide it), each in the SI prefix its data
    needs, legends beside the panels."""
    from twin.outputs.figures import plot_quantity, time_axes

    panels = [(title, [n for n in names if n in base.signals and n in cand.signals], unit)
              for title, names, unit in FIGURE_PANELS]  # fmt: skip
    panels = [p for p in panels if p[1]]
    fig, axes = time_axes(len(panels), 2.0 * len(panels) + 0.8)
    styles = ("-", "--", "-.", ":")
    for ax, (title, names, unit) in zip(axes, panels, strict=True):
        named = [(n, cand.signals[n][0] - base.signals[n][0], styles[i % 4])
                 for i, n in enumerate(names)]  # fmt: skip
        plot_quantity(ax, base.time_s, named, f"{title}\ndifference", unit)
    fig.suptitle(f"candidate - baseline: {cand.path} - {base.path}", fontsize=10)
    return fig


def figure(base: RunDir, cand: RunDir, path: Path) -> Path:
    """`draw_figure` written to `path` whole (a temporary name renamed into place)."""
    import matplotlib.pyplot as plt

    fig = draw_figure(base, cand)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial.png")
    fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path
