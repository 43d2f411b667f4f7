"""The record of a run: sampled states, commands and controller internals, in SI units.

Produced by the loop, consumed by the summary, the figures and the recorders; it never holds a
reference back into a simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from twin.core.errors import SimulationError

if TYPE_CHECKING:  # a record names its scenario; the config does not depend on records
    from twin.config import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """n samples of a run. Columns of p/pdot: x, y, phi, delta, th1, th2, phi1, phi2."""

    time_s: FloatArray  # (n,)
    p: FloatArray  # (n, 8)
    pdot: FloatArray  # (n, 8)
    u: FloatArray  # (n, 4) wheel accelerations commanded [th1dd, th2dd, phi1dd, phi2dd]
    reference: FloatArray  # (n, 4) x_d, y_d, phi_d, delta_d
    reference_rate: FloatArray  # (n, 4) their time derivatives
    #: The controller's own diagnostics by the names it gave them, (n,) or (n, k) each
    #: (the paper's: v, steer_rate_unfiltered, steer_rate_filtered, filter_rate, surface).
    signals: dict[str, FloatArray] = field(default_factory=dict)
    #: With `[sensing]`: what the controller observed (the observer's estimate, (n, 8) each;
    #: the truth under the truth observer), and each sensor's reading as it had arrived
    #: (n,), by its name (NaN before its first).
    estimate_p: FloatArray | None = None
    estimate_pdot: FloatArray | None = None
    measured: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def eta(self) -> FloatArray:
        """(n, 4) th1dot, th2dot, phi1dot, phi2dot."""
        return self.pdot[:, 4:]

    @property
    def error(self) -> FloatArray:
        """(n, 4) actual - reference for x, y, phi, delta."""
        return self.p[:, :4] - self.reference

    @property
    def error_rate(self) -> FloatArray:
        """(n, 4) d/dt of `error`."""
        return self.pdot[:, :4] - self.reference_rate

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def first(self, n: int) -> Trajectory:
        """The first n samples, every field (a run cut short, as a record)."""
        cut: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, dict):
                cut[f.name] = {k: v[:n].copy() for k, v in value.items()}
            else:
                cut[f.name] = None if value is None else value[:n].copy()
        return Trajectory(**cut)

    def save_npz(self, path: Path) -> None:
        """Write every field (and eta) to a compressed .npz; names as in this class, the
        controller's signals as ``signal.<name>``, the readings as ``measured.<name>``, the
        estimate only with sensing."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self)
                  if f.name not in _DICTS and getattr(self, f.name) is not None}  # fmt: skip
        arrays.update({f"{SIGNAL_PREFIX}{k}": v for k, v in self.signals.items()})
        arrays.update({f"{MEASURED_PREFIX}{k}": v for k, v in self.measured.items()})
        np.savez_compressed(path, eta=self.eta, **arrays)

    @classmethod
    def load_npz(cls, path: Path) -> Trajectory:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        named = {prefix: {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
                 for prefix in (SIGNAL_PREFIX, MEASURED_PREFIX)}  # fmt: skip
        plain = {f.name: arrays[f.name] for f in fields(cls)
                 if f.name not in _DICTS and f.name in arrays}  # fmt: skip
        return cls(**plain, signals=named[SIGNAL_PREFIX], measured=named[MEASURED_PREFIX])


#: How the controller's signals and the sensors' readings are named in trajectory.npz.
SIGNAL_PREFIX, MEASURED_PREFIX = "signal.", "measured."
_DICTS = ("signals", "measured")


#: The twin's own fields of a sample (`twin.plants.mujoco.plant.MujocoPlant.sample`: a
#: `TwinRecord`'s fields), in the order of a table row (`twin.records.table`): name and width.
#: The compiled backend indexes rows by them.
TWIN_SAMPLE_LAYOUT: tuple[tuple[str, int], ...] = (
    ("normal_force_n", 2), ("slip_along_m_s", 2), ("slip_across_m_s", 2), ("slip_ratio", 2),
    ("sliding", 2), ("friction_force_n", 2), ("traction_along_n", 2), ("traction_across_n", 2),
    ("lost_contact", 2), ("buckle_height_m", 1), ("constraint_residual", 4),
    ("analytic_p", 4), ("reconstruction_p", 4),
)  # fmt: skip
#: Its fields that are flags.
TWIN_SAMPLE_FLAGS = ("sliding", "lost_contact")


@dataclass(frozen=True)
class TwinRecord:
    """What only the MuJoCo twin measures, sampled with its `Trajectory` (n samples)."""

    normal_force_n: FloatArray  # (n, 2) per nip
    slip_along_m_s: FloatArray  # (n, 2) sheet minus wheel surface velocity, along heading
    slip_across_m_s: FloatArray  # (n, 2) ... across the heading
    slip_ratio: FloatArray  # (n, 2) |v_slip| / (r |th_dot|)
    sliding: NDArray[np.bool_]  # (n, 2) friction force on the cone
    friction_force_n: FloatArray  # (n, 2) tangential contact force: the traction supplied
    traction_along_n: FloatArray  # (n, 2) traction on the sheet along the heading
    traction_across_n: FloatArray  # (n, 2) ... across it
    lost_contact: NDArray[np.bool_]  # (n, 2) normal force below 10 % of the nip load
    buckle_height_m: FloatArray  # (n,)
    constraint_residual: FloatArray  # (n, 4) A(p) pdot on the measured state (eq 7), m/s
    analytic_p: FloatArray  # (n, 4) x, y, phi, delta of the no-slip kinematics (eqs 9-12)
    reconstruction_p: FloatArray  # (n, 4) ... the same plus the measured contact slip
    real_time_factor: float
    #: The creep law the run used (`MujocoPlant.creep_report`): mode, K, impratio, saturation.
    creep: dict[str, Any] = field(default_factory=dict)

    def save_npz(self, path: Path) -> None:
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "creep"}
        np.savez_compressed(path, **arrays)


@dataclass(frozen=True)
class RunResult:
    """A finished (or failed) run: its record so far, and the error that stopped it."""

    scenario: Scenario
    plant: str
    trajectory: Trajectory
    wall_time_s: float
    error: SimulationError | None = None
    twin: TwinRecord | None = None
    #: (n, 2) whether each nip slid, from a plant that models its cone but keeps no
    #: `TwinRecord` (the analytic creep plant); the twin's is `twin.sliding`.
    plant_sliding: NDArray[np.bool_] | None = None

    @property
    def sliding(self) -> NDArray[np.bool_] | None:
        """(n, 2) whether each nip slid, where the plant says (None on a no-slip plant)."""
        return self.twin.sliding if self.twin is not None else self.plant_sliding

    @property
    def completed(self) -> bool:
        return self.error is None
