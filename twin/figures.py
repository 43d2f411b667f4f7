"""The paper's Figs 5-8 drawn from a run's `Trajectory` (a sink: it only reads the record).

Fig. 5 position errors (x, y in mm; phi in deg), Fig. 6 steering angles, Fig. 7 wheel angular
velocities, Fig. 8 the buckle delta against its reference. Units are converted here, at the
edge; the record stays SI.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: the twin runs headless in CI
import matplotlib.pyplot as plt
import numpy as np

from twin.model import DELTA, PHI1, PHI2, TH1, TH2
from twin.trajectory import Trajectory, TwinRecord

DPI = 120


def _finish(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def fig5_position_errors(tr: Trajectory, path: Path, title: str) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    err = tr.error
    series = [
        (err[:, 0] * 1e3, "x - x_d [mm]", "lateral"),
        (err[:, 1] * 1e3, "y - y_d [mm]", "longitudinal"),
        (np.degrees(err[:, 2]), "phi - phi_d [deg]", "skew"),
    ]
    for ax, (values, label, name) in zip(axes, series, strict=True):
        ax.plot(tr.time_s, values, lw=1.5)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(label)
        ax.set_title(f"{name} error", fontsize=10, loc="left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig. 5  Paper position errors ({title})")
    return _finish(fig, path)


def _per_wheel(tr: Trajectory, values: Any, ylabel: str, title: str, path: Path,
               zero_line: bool = False) -> Path:  # fmt: skip
    """Wheel 1 and wheel 2 of one signal ((n, 2) `values`) against time."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, (label, style) in enumerate((("wheel 1", "-"), ("wheel 2", "--"))):
        ax.plot(tr.time_s, values[:, k], label=label, ls=style)
    if zero_line:
        ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return _finish(fig, path)


def fig6_steering(tr: Trajectory, path: Path, title: str) -> Path:
    title = f"Fig. 6  Wheels' steering angles ({title})"
    return _per_wheel(tr, np.degrees(tr.p[:, [PHI1, PHI2]]), "steering angle phi1, phi2 [deg]",
                      title, path, zero_line=True)  # fmt: skip


def fig7_wheel_speeds(tr: Trajectory, path: Path, title: str) -> Path:
    return _per_wheel(tr, tr.pdot[:, [TH1, TH2]], "rolling rate th1 dot, th2 dot [rad/s]",
                      f"Fig. 7  Wheels' angular velocities ({title})", path)  # fmt: skip


def fig8_buckle(tr: Trajectory, path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(tr.time_s, tr.p[:, DELTA] * 1e6, label="delta")
    ax.plot(tr.time_s, tr.reference[:, DELTA] * 1e6, label="delta_d (reference)", ls=":")
    ax.axhline(0.0, color="r", lw=0.8, label="stretch below this line")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("buckle delta [um]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(f"Fig. 8  Buckle delta ({title})")
    return _finish(fig, path)


def paper_figures(tr: Trajectory, out_dir: Path, title: str) -> list[Path]:
    """Write fig5.png .. fig8.png into out_dir; returns their paths."""
    if len(tr) < 2 or not math.isfinite(float(tr.time_s[-1])):
        return []
    makers = [fig5_position_errors, fig6_steering, fig7_wheel_speeds, fig8_buckle]
    return [make(tr, out_dir / f"fig{5 + i}.png", title) for i, make in enumerate(makers)]


def fig_slip(tr: Trajectory, twin: TwinRecord, path: Path, title: str) -> Path:
    """Slip at each nip: along and across the wheel heading (mm/s), and when it slides."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for k, style in ((0, "-"), (1, "--")):
        label = f"nip {k + 1}"
        axes[0].plot(tr.time_s, twin.slip_along_m_s[:, k] * 1e3, style, label=label)
        axes[1].plot(tr.time_s, twin.slip_across_m_s[:, k] * 1e3, style, label=label)
        axes[2].plot(tr.time_s, twin.normal_force_n[:, k], style, label=label)
        sliding = twin.sliding[:, k]
        if sliding.any():
            axes[2].plot(tr.time_s[sliding], twin.normal_force_n[sliding, k], "x", ms=3,
                         label=f"{label} sliding")  # fmt: skip
    axes[0].set_ylabel("slip along heading [mm/s]")
    axes[1].set_ylabel("slip across heading [mm/s]")
    axes[2].set_ylabel("normal force [N]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Slip at the nips: sheet minus wheel surface velocity ({title})")
    return _finish(fig, path)


def fig_buckle(tr: Trajectory, twin: TwinRecord, path: Path, title: str) -> Path:
    """delta from the simulated sheet beside the no-slip kinematics and the slip
    reconstruction, the buckle height, and what the twin departs from each."""
    fig, axes = plt.subplots(4, 1, figsize=(7, 9.5), sharex=True)
    t = tr.time_s
    delta = tr.p[:, DELTA] * 1e6
    axes[0].plot(t, delta, label="twin (from the sheet)")
    axes[0].plot(t, twin.reconstruction_p[:, DELTA] * 1e6, "-.", lw=0.9,
                 label="no-slip kinematics + measured slip")  # fmt: skip
    axes[0].plot(t, twin.analytic_p[:, DELTA] * 1e6, ":", label="no-slip kinematics")
    axes[0].plot(t, tr.reference[:, DELTA] * 1e6, "--", lw=0.8, label="reference")
    axes[0].axhline(0.0, color="r", lw=0.8)
    # Scaled to the twin and its reference: the no-slip curve may run off it by millimetres.
    low = min(float(delta.min()), float(tr.reference[:, DELTA].min() * 1e6), 0.0)
    high = max(float(delta.max()), float(tr.reference[:, DELTA].max() * 1e6))
    pad = 0.15 * (high - low) + 0.1
    axes[0].set_ylim(low - pad, high + pad)
    axes[0].set_ylabel("buckle delta [um]")
    axes[1].plot(t, twin.buckle_height_m * 1e6)
    axes[1].set_ylabel("buckle height [um]")
    for ax, other, name in ((axes[2], twin.analytic_p, "no-slip kinematics"),
                            (axes[3], twin.reconstruction_p, "reconstruction")):  # fmt: skip
        div = tr.p[:, :4] - other
        ax.plot(t, div[:, 0] * 1e6, label="x [um]")
        ax.plot(t, div[:, 1] * 1e6, label="y [um]")
        ax.plot(t, div[:, 2] * 1e6, label="phi [urad]")
        ax.plot(t, div[:, 3] * 1e6, label="delta [um]")
        ax.set_ylabel(f"twin - {name}", fontsize=8)
        ax.legend(fontsize=7, ncol=4)
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Buckle and the twin against the no-slip kinematics ({title})")
    return _finish(fig, path)


def twin_figures(tr: Trajectory, twin: TwinRecord, out_dir: Path, title: str) -> list[Path]:
    if len(tr) < 2:
        return []
    return [
        fig_slip(tr, twin, out_dir / "slip.png", title),
        fig_buckle(tr, twin, out_dir / "buckle.png", title),
    ]
