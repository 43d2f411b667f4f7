"""Where the sheet is at t = 0 and how it is made, shared by the sheet models' builders and
readers: its layout under the nips, its reference point C, the initial arch, its stiffness.

Material coordinates (u, v): u across the sheet from its left edge, v along travel from the
sheet's centre line (v = 0 at mid-length). C is rigid with the flat part left of nip 1.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.config import HINGE_ARMATURE_FACTOR, Scenario
from twin.core.errors import ConfigError, SimulationError

FloatArray = NDArray[np.float64]


def hinge_stiffness(scenario: Scenario) -> float:
    """k = D L / w, N m/rad, for strips w = W / N wide and L long."""
    s = scenario.sheet
    return s.bending_rigidity_n_m * s.length_m / (s.width_m / s.n_strips)


def hinge_armature(scenario: Scenario) -> float:
    """The hinges' armature, kg m^2: `HINGE_ARMATURE_FACTOR` times a strip's own rotary
    inertia m w^2 / 12 (`twin.config.SheetConfig`, which says why)."""
    s = scenario.sheet
    w = s.width_m / s.n_strips
    mass = s.grammage_g_m2 * 1e-3 * w * s.length_m
    return HINGE_ARMATURE_FACTOR * mass * w * w / 12.0


def sheet_layout(scenario: Scenario) -> tuple[np.ndarray, float, np.ndarray]:
    """World (x, y) of the root strip's centre, the sheet's yaw at t = 0, and the nips'
    material coordinates u (from the sheet's left edge), shape (2,).

    The sheet's reference point C (`reference_point_local`) is placed at the scenario's
    initial (x, y, phi). Raises `ConfigError` if the sheet does not lie under both nips.
    """
    sh, ini, b = scenario.sheet, scenario.initial, scenario.mechanism.nip_half_span_m
    c, s = math.cos(ini.phi_rad), math.sin(ini.phi_rad)
    rot = np.array([[c, -s], [s, c]])
    root = np.array([ini.x_m, ini.y_m]) - rot @ reference_point_local(scenario)[:2]
    w = sh.width_m / sh.n_strips
    u_nips = np.zeros(2)
    for k, x_nip in enumerate((-b, b)):
        # The nip point in the root strip's frame, then in sheet material coordinates.
        local = rot.T @ (np.array([x_nip, 0.0]) - root)
        u, v = local[0] + w / 2.0, local[1] + sh.length_m / 2.0  # from left and trailing edges
        if not (0.0 < u < sh.width_m and 0.0 < v < sh.length_m):
            raise ConfigError(
                f"at t = 0 nip {k + 1} (x = {x_nip:+.3f} m) is not on the sheet: it falls at "
                f"({u:.4f}, {v:.4f}) m from the sheet's left and trailing edges, outside "
                f"{sh.width_m} x {sh.length_m} m; move the sheet (initial.*) or resize it (sheet.*)"
            )
        u_nips[k] = u
    return root, ini.phi_rad, u_nips


def nip_material_u(scenario: Scenario) -> np.ndarray:
    """(2,) where the nips sit across the sheet at t = 0 (material u from its left edge)."""
    return sheet_layout(scenario)[2]


def reference_point_local(scenario: Scenario) -> np.ndarray:
    """C in the root strip's frame: the centre line, `reference_from_leading_edge_m` behind
    the leading edge (+y is the direction of travel)."""
    sh = scenario.sheet
    w = sh.width_m / sh.n_strips
    return np.array(
        [sh.width_m / 2.0 - w / 2.0, sh.length_m / 2.0 - sh.reference_from_leading_edge_m, 0.0]
    )


def arch_height_m(scenario: Scenario, u_nips: np.ndarray) -> float:
    """Height of the raised-cosine arch over the span whose excess length is the scenario's
    initial buckle: delta = (pi h)^2 / (4 l) for z = h/2 (1 - cos(2 pi s / l))."""
    span = float(u_nips[1] - u_nips[0])
    return 2.0 / math.pi * math.sqrt(scenario.sheet.initial_buckle_m * span)


def arch_angles(scenario: Scenario, u_nips: np.ndarray) -> np.ndarray:
    """Initial hinge angles, shape (n - 1,): a raised-cosine arch between the nips' material
    coordinates (excess length `initial_buckle_m`), flat outside, with zero slope at the nips
    (as a sheet clamped in a nip takes); gravity then settles it into a ruck (the plant's
    reset). Each strip's tilt is the chord of the arch over its width, so the heights close
    exactly: the sheet is at platen level at both nips."""
    sh = scenario.sheet
    n, w = sh.n_strips, sh.width_m / sh.n_strips
    edges = np.arange(n + 1) * w
    u1, u2 = u_nips
    inside = (edges > u1) & (edges < u2)
    height = arch_height_m(scenario, u_nips)
    z = np.where(inside, 0.5 * height * (1.0 - np.cos(2 * np.pi * (edges - u1) / (u2 - u1))), 0.0)
    tilt = np.arcsin(np.diff(z) / w)  # (n,) each strip's angle up from the platen
    return -np.diff(tilt)  # a hinge turn about +y that lifts the next strip is negative


def cross(w: FloatArray, r: FloatArray) -> FloatArray:
    """w x r for 3-vectors, written out: np.cross costs ~45 us a call on small arrays."""
    return np.array(
        [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]
    )


def yaw_of(quat: FloatArray) -> float:
    """The yaw of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def missing(point: FloatArray, time_s: float) -> SimulationError:
    """The error of a point with no sheet under it."""
    return SimulationError(
        f"the sheet has left the nip at ({point[0]:.4f}, {point[1]:.4f}) m", time_s=time_s
    )
