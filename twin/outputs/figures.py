"""The run's figures, drawn from its `Trajectory` (and the twin's `TwinRecord`): sinks that
only read the record.

The paper's Figs 5-8: position errors, steering angles, wheel angular velocities, the buckle
against its reference. The twin's: slip.png (slip along and across each nip's heading, the
normal force, and when each nip slid or lost contact) and buckle.png (delta from the sheet
beside the no-slip kinematics and the slip reconstruction, the buckle's height, and what the
twin departs from each).

Read at a glance: one quantity per axis with its unit in the label, the SI prefix chosen by
the data's magnitude (`scaled`: 20.8 mm, not 2.08e4 um), legends beside the axes, never on
the data, long or chattering series drawn as their envelope (`series`), and the states of a
nip (sliding, lost contact) on strips of their own. The record stays SI; units are converted
here, at the edge. `draw_*` return the figure (tests read its axes); the others write PNGs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: the twin runs headless in CI
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from twin.core.model import DELTA, PHI1, PHI2, TH1, TH2
from twin.core.units import factor_of, scaled_together
from twin.records.trajectory import Trajectory, TwinRecord

DPI = 120
#: Above this many samples a series is drawn as its envelope (min to max per bin, and the
#: bin's mean): chatter reads as a band, not a solid block of lines.
MAX_POINTS = 1500
WHEEL_STYLES = (("wheel 1", "-", "C0"), ("wheel 2", "--", "C1"))
NIP_STYLES = (("nip 1", "-", "C0"), ("nip 2", "--", "C1"))


def series(ax: Axes, t: np.ndarray, y: np.ndarray, label: str, style: str = "-",
           color: str | None = None, lw: float = 1.3) -> None:  # fmt: skip
    """One series against time; past `MAX_POINTS` samples its envelope (the band from min
    to max of each bin) under the bins' means."""
    if len(t) <= MAX_POINTS:
        ax.plot(t, y, style, color=color, lw=lw, label=label)
        return
    bins = MAX_POINTS // 2
    edges = np.linspace(0, len(t), bins + 1).astype(int)
    lo, hi, mean, tb = (np.empty(bins) for _ in range(4))
    for i in range(bins):
        chunk = y[edges[i] : edges[i + 1]]
        finite = chunk[np.isfinite(chunk)]
        lo[i], hi[i], mean[i] = (
            (finite.min(), finite.max(), finite.mean()) if finite.size else (np.nan,) * 3
        )
        tb[i] = t[(edges[i] + edges[i + 1] - 1) // 2]
    (line,) = ax.plot(tb, mean, style, color=color, lw=lw, label=label)
    ax.fill_between(tb, lo, hi, color=line.get_color(), alpha=0.25, lw=0)


def legend_beside(ax: Axes, **kwargs: Any) -> None:
    """The axes' legend to the right of it, never on the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8,
              frameon=False, **kwargs)  # fmt: skip


def time_axes(rows: int, height: float) -> tuple[Figure, list[Axes]]:
    """`rows` axes over one time axis, gridded, the last labelled "time [s]"."""
    fig, axes = plt.subplots(rows, 1, figsize=(8.5, height), sharex=True, squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    return fig, list(axes[:, 0])


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")  # the legends beside the axes included
    plt.close(fig)
    return path


def plot_quantity(ax: Axes, t: np.ndarray, named: Sequence[tuple[str, np.ndarray, str]],
                   quantity: str, unit: str) -> None:  # fmt: skip
    """Series of one quantity (`named`: label, SI values, line style) on one axis, in one
    prefixed unit, labelled "quantity [unit]", their legend beside it."""
    values, prefixed = scaled_together([v for _, v, _ in named], unit)
    for (label, _, style), v in zip(named, values, strict=True):
        series(ax, t, v, label, style)
    ax.set_ylabel(f"{quantity} [{prefixed}]" if prefixed else quantity)
    ax.ticklabel_format(axis="y", style="plain", useOffset=False)  # the unit says it all
    if len(named) > 1:
        legend_beside(ax)


# ------------------------------------------------------------------- the paper's figures
def draw_fig5(tr: Trajectory, title: str) -> Figure:
    fig, axes = time_axes(3, 7)
    err, t = tr.error, tr.time_s
    for ax, (k, quantity, unit) in zip(
        axes, ((0, "x - x_d", "m"), (1, "y - y_d", "m"), (2, "phi - phi_d", "deg")), strict=True
    ):
        values = np.degrees(err[:, k]) if unit == "deg" else err[:, k]
        plot_quantity(ax, t, [(quantity, values, "-")], quantity, unit)
        ax.axhline(0.0, color="k", lw=0.6)
    fig.suptitle(f"Fig. 5  Position errors ({title})")
    return fig


def _draw_per_wheel(tr: Trajectory, values: np.ndarray, quantity: str, unit: str,
                    title: str) -> Figure:  # fmt: skip
    fig, (ax,) = time_axes(1, 4)
    named = [(label, values[:, k], style) for k, (label, style, _) in enumerate(WHEEL_STYLES)]
    plot_quantity(ax, tr.time_s, named, quantity, unit)
    ax.set_title(title)
    return fig


def draw_fig6(tr: Trajectory, title: str) -> Figure:
    fig = _draw_per_wheel(tr, np.degrees(tr.p[:, [PHI1, PHI2]]), "steering angle phi1, phi2", "deg",
                          f"Fig. 6  Steering angles ({title})")  # fmt: skip
    fig.axes[0].axhline(0.0, color="k", lw=0.6)
    return fig


def draw_fig7(tr: Trajectory, title: str) -> Figure:
    return _draw_per_wheel(tr, tr.pdot[:, [TH1, TH2]], "rolling rate th1 dot, th2 dot",
                           "rad/s", f"Fig. 7  Wheels' angular velocities ({title})")  # fmt: skip


def draw_fig8(tr: Trajectory, title: str) -> Figure:
    fig, (ax,) = time_axes(1, 4)
    named = [("delta", tr.p[:, DELTA], "-"), ("delta_d (reference)", tr.reference[:, DELTA], ":")]
    plot_quantity(ax, tr.time_s, named, "buckle delta", "m")
    ax.axhline(0.0, color="r", lw=0.8, label="stretched below this line")
    legend_beside(ax)
    ax.set_title(f"Fig. 8  Buckle delta ({title})")
    return fig


PAPER_FIGURES = (("fig5.png", draw_fig5), ("fig6.png", draw_fig6), ("fig7.png", draw_fig7),
                 ("fig8.png", draw_fig8))  # fmt: skip


def paper_figures(tr: Trajectory, out_dir: Path, title: str) -> list[Path]:
    """Write fig5.png .. fig8.png into out_dir; returns their paths."""
    if len(tr) < 2 or not math.isfinite(float(tr.time_s[-1])):
        return []
    return [_save(draw(tr, title), out_dir / name) for name, draw in PAPER_FIGURES]


# ----------------------------------------------------------------------- the twin's figures
def _spans(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """The intervals of time where `on` holds, as (start, width) (a sample holds until the
    next)."""
    if not on.any():
        return []
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    padded = np.concatenate([[False], on, [False]]).astype(int)
    starts, ends = np.flatnonzero(np.diff(padded) == 1), np.flatnonzero(np.diff(padded) == -1)
    return [(float(t[s]), float(t[e - 1] - t[s]) + step) for s, e in zip(starts, ends, strict=True)]


def draw_slip(tr: Trajectory, twin: TwinRecord, title: str) -> Figure:
    """Slip at each nip (sheet minus wheel surface velocity) along and across its heading,
    the normal force, and a strip per nip and state showing when it slid or lost contact."""
    fig, axes = time_axes(4, 9)
    strip, t = axes[3], tr.time_s
    slips = ((axes[0], twin.slip_along_m_s, "slip along heading"),
             (axes[1], twin.slip_across_m_s, "slip across heading"))  # fmt: skip
    for ax, values, quantity in slips:
        named = [(label, values[:, k], style) for k, (label, style, _) in enumerate(NIP_STYLES)]
        plot_quantity(ax, t, named, quantity, "m/s")
        ax.axhline(0.0, color="k", lw=0.6)
    named = [(label, twin.normal_force_n[:, k], style)
             for k, (label, style, _) in enumerate(NIP_STYLES)]  # fmt: skip
    plot_quantity(axes[2], t, named, "normal force", "N")
    rows: list[str] = []
    for k, (label, _, color) in enumerate(NIP_STYLES):
        for state, on, shade in (("slides", twin.sliding[:, k], color),
                                 ("lost contact", twin.lost_contact[:, k], "k")):  # fmt: skip
            y = len(rows)
            strip.broken_barh(_spans(t, np.asarray(on, dtype=bool)), (y + 0.15, 0.7),
                              color=shade)  # fmt: skip
            rows.append(f"{label} {state}")
    strip.set_yticks([i + 0.5 for i in range(len(rows))], rows, fontsize=8)
    strip.set_ylim(0, len(rows))
    strip.invert_yaxis()
    strip.grid(False, axis="y")
    fig.suptitle(f"Slip at the nips: sheet minus wheel surface velocity ({title})")
    return fig


def draw_buckle(tr: Trajectory, twin: TwinRecord, title: str) -> Figure:
    """delta from the simulated sheet beside the no-slip kinematics and the slip
    reconstruction, the buckle height, and what the twin departs from each (lengths and the
    angle on axes of their own)."""
    fig, axes = time_axes(6, 13)
    t = tr.time_s
    delta, reference = tr.p[:, DELTA], tr.reference[:, DELTA]
    named = [("twin (from the sheet)", delta, "-"),
             ("no-slip kinematics + measured slip", twin.reconstruction_p[:, DELTA], "-."),
             ("reference", reference, "--")]  # fmt: skip
    values, unit = scaled_together([v for _, v, _ in named], "m")
    factor = factor_of("m", unit)
    for (label, _, style), v in zip(named, values, strict=True):
        series(axes[0], t, v, label, style)
    no_slip = twin.analytic_p[:, DELTA] / factor
    series(axes[0], t, no_slip, "no-slip kinematics (may leave the axis)", ":")
    axes[0].axhline(0.0, color="r", lw=0.8, label="stretched below this line")
    # Scaled to the twin, its reconstruction and its reference: the no-slip curve may run off
    # it by millimetres.
    low = min(min(float(np.nanmin(v)) for v in values), 0.0)
    high = max(float(np.nanmax(v)) for v in values)
    pad = 0.15 * (high - low) or 1.0
    axes[0].set_ylim(low - pad, high + pad)
    axes[0].set_ylabel(f"buckle delta [{unit}]")
    legend_beside(axes[0])
    plot_quantity(axes[1], t, [("buckle height", twin.buckle_height_m, "-")], "buckle height",
                   "m")  # fmt: skip
    for row, other, name in ((2, twin.analytic_p, "no-slip kinematics"),
                             (4, twin.reconstruction_p, "reconstruction")):  # fmt: skip
        div = tr.p[:, :4] - other
        lengths = [("x", div[:, 0], "-"), ("y", div[:, 1], "--"), ("delta", div[:, 3], "-.")]
        plot_quantity(axes[row], t, lengths, f"twin - {name}\nx, y, delta", "m")
        plot_quantity(axes[row + 1], t, [("phi", div[:, 2], "-")], f"twin - {name}\nphi",
                       "rad")  # fmt: skip
    fig.suptitle(f"Buckle and the twin against the no-slip kinematics ({title})")
    return fig


def twin_figures(tr: Trajectory, twin: TwinRecord, out_dir: Path, title: str) -> list[Path]:
    if len(tr) < 2:
        return []
    return [
        _save(draw_slip(tr, twin, title), out_dir / "slip.png"),
        _save(draw_buckle(tr, twin, title), out_dir / "buckle.png"),
    ]
