"""The paper's Figs 5-8 drawn from a run's `Trajectory` (a sink: it only reads the record).

Fig. 5 position errors (x, y in mm; phi in deg), Fig. 6 steering angles, Fig. 7 wheel angular
velocities, Fig. 8 the buckle delta against its reference. Units are converted here, at the
edge; the record stays SI.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: the twin runs headless in CI
import matplotlib.pyplot as plt
import numpy as np

from twin.model import DELTA, PHI1, PHI2, TH1, TH2
from twin.trajectory import Trajectory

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


def fig6_steering(tr: Trajectory, path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(tr.time_s, np.degrees(tr.p[:, PHI1]), label="wheel 1 (phi1)")
    ax.plot(tr.time_s, np.degrees(tr.p[:, PHI2]), label="wheel 2 (phi2)", ls="--")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("steering angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"Fig. 6  Wheels' steering angles ({title})")
    return _finish(fig, path)


def fig7_wheel_speeds(tr: Trajectory, path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(tr.time_s, tr.pdot[:, TH1], label="wheel 1 (th1 dot)")
    ax.plot(tr.time_s, tr.pdot[:, TH2], label="wheel 2 (th2 dot)", ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("rolling angular velocity [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"Fig. 7  Wheels' angular velocities ({title})")
    return _finish(fig, path)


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
