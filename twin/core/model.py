"""The paper's analytic model of the steerable nips (Sec. II-III), errata corrected ("erratum N"
is item N of docs/model.md, "Corrections to the printed equations").

This module owns the equations: the Pfaffian constraints A(p) (eq 7), the kinematics G(p)
(eqs 9-13), the dynamics C(p, pdot), B(p) (eqs 15-17) and the input-output linearisation
M(x), N(x), N^-1(x) (eqs 19-20). It never imports mujoco: the controller and the analytic plant
both build on it.

Coordinates (docs/model.md, "The mechanism and its coordinates"):
``p = [x, y, phi, delta, th1, th2, phi1, phi2]`` with x lateral, y longitudinal (direction of
travel), phi the sheet angle (counter-clockwise), delta the buckle (extra paper between the
nips), th_k the wheel rolling angles and phi_k the steering angles (clockwise, so a positive
steer pushes the sheet towards +x). Wheel k rolls along
``j_k = (sin phi_k, cos phi_k)``; nip 1 is at (-b, 0), nip 2 at (b + delta, 0) (eqs 1-2).
``eta = [th1dot, th2dot, phi1dot, phi2dot]`` (erratum 9).

Each formula is written once, in a *kernel* (`g_entries`, `m_entries`, ...) that uses only
arithmetic on its arguments, the sines and cosines of the steering angles passed in: the same
kernel evaluates Python floats, numpy arrays of any shape (batches of states), or compiles into
numba code (`register_jitable` leaves the Python function as it is and lets jitted callers,
the compiled closed loop of `twin.engine.closed_loop`, inline it). `NipModel`'s methods assemble the
kernels' entries into the paper's matrices for arrays whose *last* axis holds the
components, p of shape (..., 8).

The buckle-rate sign is an explicit option (`BuckleConvention`): the paper prints
``deltadot = r sin(phi2) th2dot - r sin(phi1) th1dot`` (eq 12, `PAPER`); for nips fixed in the
machine with the paper flowing through them, the material balance between the nips suggests the
opposite sign (`MATERIAL`, docs/model.md, "The buckle's sign"). The sign enters as
``sigma = +1`` or ``-1`` in a34, a44 (eq 7), g41, g42 (eq 12), c4, n43, n44 (eqs 16, 19) and
in24, in44 (eq 20); rows 1-3 of every matrix are the same under both conventions.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twin.core.errors import ConfigError
from twin.core.kernel import kernel

FloatArray = NDArray[np.float64]
#: A float or a numpy array: what the kernels compute on.
Num = Any

#: Indices into p (and pdot): named so that no caller counts positions by hand.
X, Y, PHI, DELTA, TH1, TH2, PHI1, PHI2 = range(8)
#: The controlled outputs (eq 18): y = h(x) = (x, y, phi, delta).
OUTPUTS = (X, Y, PHI, DELTA)
N_COORDS = 8
N_INPUTS = 4


class BuckleConvention(enum.Enum):
    """Sign of the buckle rate in eq 12 (docs/model.md, "The buckle's sign")."""

    #: As printed: deltadot = r sin(phi2) th2dot - r sin(phi1) th1dot. Reproduces the paper.
    PAPER = "paper"
    #: Material balance between fixed nips: deltadot = r sin(phi1) th1dot - r sin(phi2) th2dot.
    MATERIAL = "material"

    @property
    def sigma(self) -> float:
        return 1.0 if self is BuckleConvention.PAPER else -1.0


# --------------------------------------------------------------------------------- kernels
# Arguments: b, r (geometry), sg (sigma), x, y, d (= delta) and c1, s1, c2, s2 (cos and sin of
# phi1, phi2); w1, w2 are th1dot, th2dot. Returned tuples list the paper's entries in order.


@kernel
def g_entries(b: float, r: float, sg: float, x: Num, y: Num, d: Num,
              c1: Num, s1: Num, c2: Num, s2: Num) -> tuple[Num, ...]:  # fmt: skip
    """(g11, g12, g21, g22, g31, g32, g41, g42) of G(p), eqs 9-12 (= b_ij of B, erratum 5)."""
    rl = r / (2.0 * b + d)
    return (
        r * s1 + y * rl * c1,
        -y * rl * c2,
        r * c1 - (x + b) * rl * c1,
        (x + b) * rl * c2,
        -rl * c1,
        rl * c2,
        -sg * r * s1,
        sg * r * s2,
    )


@kernel
def sheet_rates(sg: float, x: Num, y: Num, d: Num, x1: Num, y1: Num, x2: Num,
                v1x: Num, v1y: Num, v2x: Num, v2y: Num) -> tuple[Num, Num, Num, Num]:  # fmt: skip
    """(xdot, ydot, phidot, deltadot) of the sheet whose material at nip 1, at (x1, y1), moves
    at (v1x, v1y) and at nip 2, at x2 on the nip line, at (v2x, v2y): the kinematics behind eqs 9-12
    before the no-slip constraints are put in. The sheet turns as a whole, at the difference
    of the nips' longitudinal velocities over their distance (x2 - x1 + delta, the paper's
    2b + delta); C at (x, y) moves rigidly with the material at nip 1; delta grows by the
    lateral material flow into the span (sign as `BuckleConvention`). At the nominal nips
    (-b, 0), (b, 0) with v_k = r th_k dot (sin phi_k, cos phi_k), the no-slip velocities, it
    is G(p) eta exactly (tested); with the wheel-side velocities at the measured contact
    points plus the measured slip, it is the twin's reconstruction."""
    phid = (v2y - v1y) / (x2 - x1 + d)
    return (v1x - (y - y1) * phid, v1y + (x - x1) * phid, phid, -sg * (v1x - v2x))


@kernel
def m_entries(b: float, x: Num, y: Num, d: Num,
              xd: Num, yd: Num, phid: Num, dd: Num) -> tuple[Num, Num, Num]:  # fmt: skip
    """(m1, m2, m3) of M(x), eq 19 (m4 = 0); also the steering-rate-free part of c1..c3."""
    k = dd * phid / (2.0 * b + d)
    return (-phid * yd + y * k, phid * xd - (x + b) * k, -k)


@kernel
def n_steer_entries(b: float, r: float, sg: float, x: Num, y: Num, d: Num,
                    c1: Num, s1: Num, c2: Num, s2: Num,
                    w1: Num, w2: Num) -> tuple[Num, ...]:  # fmt: skip
    """(n13, n14, n23, n24, n33, n34, n43, n44): N's steering-rate columns, eq 19.

    Erratum 6: the printed (1,4) slot "n34" is n14. They are also the coefficients of
    phi1dot, phi2dot in c1..c4 (eq 16).
    """
    rl = r / (2.0 * b + d)
    rw1, rw2 = r * w1, r * w2
    return (
        rw1 * c1 - y * rl * s1 * w1,
        y * rl * s2 * w2,
        -rw1 * s1 + (x + b) * rl * s1 * w1,
        -(x + b) * rl * s2 * w2,
        rl * s1 * w1,
        -rl * s2 * w2,
        -sg * rw1 * c1,
        sg * rw2 * c2,
    )


@kernel
def n_inverse_entries(b: float, r: float, sg: float, x: Num, y: Num, d: Num,
                      c1: Num, s1: Num, c2: Num, s2: Num,
                      w1: Num, w2: Num) -> tuple[Num, ...]:  # fmt: skip
    """The 14 nonzero entries of N^-1, eq 20 simplified (erratum 7), row by row:
    (in11, in12, in13), (in21, in22, in23, in24), (in31, in32, in33), (in41 .. in44).

    in14 = in34 = 0. Rows 3-4 divide by r th_k dot: N is singular exactly when a wheel's
    rolling speed is zero (det N = sigma r^4 th1dot th2dot / (2b + delta)); callers check.
    A steering angle of 90 deg is not singular here (the printed cos/(r cos) gives 0/0).
    Only in24 and in44 carry 1/sigma (= sigma).
    """
    rw1, rw2 = r * w1, r * w2
    l2 = b - x + d
    return (
        s1 / r,
        c1 / r,
        (y * s1 - (x + b) * c1) / r,
        s2 / r,
        c2 / r,
        (y * s2 + l2 * c2) / r,
        sg * s2 / r,
        c1 / rw1,
        -s1 / rw1,
        (y * c1 + (b + x) * s1) / rw1,
        c2 / rw2,
        -s2 / rw2,
        (y * c2 - l2 * s2) / rw2,
        sg * c2 / rw2,
    )


@kernel
def apply_n_inverse(ni: tuple[Num, ...], e1: Num, e2: Num, e3: Num, e4: Num) -> tuple[Num, ...]:
    """N^-1 (e1..e4) from `n_inverse_entries`, using its structural zeros (in14 = in34 = 0)."""
    return (
        ni[0] * e1 + ni[1] * e2 + ni[2] * e3,
        ni[3] * e1 + ni[4] * e2 + ni[5] * e3 + ni[6] * e4,
        ni[7] * e1 + ni[8] * e2 + ni[9] * e3,
        ni[10] * e1 + ni[11] * e2 + ni[12] * e3 + ni[13] * e4,
    )


@kernel
def eq17_top(b: float, r: float, sg: float, p: tuple[Num, ...], pdot: tuple[Num, ...],
             u1: Num, u2: Num, c1: Num, s1: Num, c2: Num, s2: Num) -> tuple[Num, ...]:  # fmt: skip
    """Rows 9-12 of eq 17: (xdd, ydd, phidd, deltadd) = c1..c4 + b_i1 u1 + b_i2 u2."""
    x, y, d = p[X], p[Y], p[DELTA]
    g = g_entries(b, r, sg, x, y, d, c1, s1, c2, s2)
    m = m_entries(b, x, y, d, pdot[X], pdot[Y], pdot[PHI], pdot[DELTA])
    n = n_steer_entries(b, r, sg, x, y, d, c1, s1, c2, s2, pdot[TH1], pdot[TH2])
    pd1, pd2 = pdot[PHI1], pdot[PHI2]
    return (
        m[0] + n[0] * pd1 + n[1] * pd2 + g[0] * u1 + g[1] * u2,
        m[1] + n[2] * pd1 + n[3] * pd2 + g[2] * u1 + g[3] * u2,
        m[2] + n[4] * pd1 + n[5] * pd2 + g[4] * u1 + g[5] * u2,
        n[6] * pd1 + n[7] * pd2 + g[6] * u1 + g[7] * u2,
    )


@kernel
def constraint_residual(b: float, r: float, sg: float, p: Any, pdot: Any) -> tuple[Num, ...]:
    """A(p) pdot (eq 7) of one state, the rows of `NipModel.constraints` summed left to right
    (math's sin and cos: the twin's Python and compiled measurement agree to the bit)."""
    x, y, d = p[X], p[Y], p[DELTA]
    c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
    c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
    xd, yd, phid, dd = pdot[X], pdot[Y], pdot[PHI], pdot[DELTA]
    return (
        c1 * xd + -s1 * yd + (y * c1 + (x + b) * s1) * phid,
        s1 * xd + c1 * yd + (y * s1 - (x + b) * c1) * phid + -r * pdot[TH1],
        c2 * xd + -s2 * yd + (y * c2 - (-x + b + d) * s2) * phid + sg * c2 * dd,
        s2 * xd + c2 * yd + (y * s2 + (-x + b + d) * c2) * phid + sg * s2 * dd + -r * pdot[TH2],
    )


# ------------------------------------------------------------------------------ the model
@dataclass(frozen=True)
class NipModel:
    """Geometry of the mechanism and the buckle convention: everything the equations need."""

    nip_half_span_m: float  # b
    wheel_radius_m: float  # r
    convention: BuckleConvention = BuckleConvention.PAPER

    def __post_init__(self) -> None:
        for name in ("nip_half_span_m", "wheel_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not isinstance(self.convention, BuckleConvention):
            raise ConfigError(f"convention must be a BuckleConvention, got {self.convention!r}")

    @property
    def sigma(self) -> float:
        return self.convention.sigma

    def _geometry(
        self, p: FloatArray
    ) -> tuple[float, float, float, Num, Num, Num, Num, Num, Num, Num]:
        """(b, r, sigma, x, y, delta, c1, s1, c2, s2) for the kernels."""
        phi1, phi2 = p[..., PHI1], p[..., PHI2]
        return (
            self.nip_half_span_m, self.wheel_radius_m, self.sigma,
            p[..., X], p[..., Y], p[..., DELTA],
            np.cos(phi1), np.sin(phi1), np.cos(phi2), np.sin(phi2),
        )  # fmt: skip

    # ------------------------------------------------------------------ eq 7
    def constraints(self, p: ArrayLike) -> FloatArray:
        """A(p), shape (..., 4, 8): the four Pfaffian constraints A(p) pdot = 0 (eq 7).

        Rows 1 and 3: no velocity across wheel k (along i_k); rows 2 and 4: no slip along the
        rolling direction j_k. Erratum 3: nip 2 moves with the sheet plus sigma*deltadot
        laterally, hence a34, a44. Erratum 4 (row 3's missing zero) is typesetting only.
        """
        p = np.asarray(p, dtype=float)
        b, r, sg, x, y, d, c1, s1, c2, s2 = self._geometry(p)
        a = np.zeros((*p.shape[:-1], 4, N_COORDS))
        a[..., 0, X], a[..., 0, Y], a[..., 0, PHI] = c1, -s1, y * c1 + (x + b) * s1
        a[..., 1, X], a[..., 1, Y], a[..., 1, PHI] = s1, c1, y * s1 - (x + b) * c1
        a[..., 1, TH1] = -r
        a[..., 2, X], a[..., 2, Y], a[..., 2, PHI] = c2, -s2, y * c2 - (-x + b + d) * s2
        a[..., 2, DELTA] = sg * c2
        a[..., 3, X], a[..., 3, Y], a[..., 3, PHI] = s2, c2, y * s2 + (-x + b + d) * c2
        a[..., 3, DELTA] = sg * s2
        a[..., 3, TH2] = -r
        return a

    # ------------------------------------------------------------- eqs 9-13
    def kinematics(self, p: ArrayLike) -> FloatArray:
        """G(p), shape (..., 8, 4): pdot = G(p) eta (eq 13); its columns span ker A(p)."""
        p = np.asarray(p, dtype=float)
        g = np.zeros((*p.shape[:-1], N_COORDS, N_INPUTS))
        g[..., :4, :2] = np.stack(g_entries(*self._geometry(p)), axis=-1).reshape(
            (*p.shape[:-1], 4, 2)
        )
        g[..., 4:, :] = np.eye(N_INPUTS)
        return g

    def velocities(self, p: ArrayLike, eta: ArrayLike) -> FloatArray:
        """pdot = G(p) eta, shape (..., 8) (eq 13)."""
        p, eta = np.asarray(p, dtype=float), np.asarray(eta, dtype=float)
        return (self.kinematics(p) @ eta[..., None])[..., 0]

    # ------------------------------------------------------------ eqs 15-17
    def input_matrix(self, p: ArrayLike) -> FloatArray:
        """B(p) = G(p) J^-1 = G(p), shape (..., 8, 4) (eqs 14, 16; J = I; erratum 5)."""
        return self.kinematics(p)

    def drift(self, p: ArrayLike, pdot: ArrayLike) -> FloatArray:
        """C(p, pdot), shape (..., 8) (eq 16): the velocity-product terms of pddot.

        Written as printed, i.e. after substituting eqs 9-12 into d/dp[G eta] pdot (erratum 8):
        equal to the literal derivative on the constraint manifold pdot = G(p) eta, which is
        where eq 17 keeps the state. c5..c8 = 0 because J eta_dot = u (eq 14).
        """
        p, pdot = np.asarray(p, dtype=float), np.asarray(pdot, dtype=float)
        return self.state_derivative(np.concatenate([p, pdot], axis=-1), np.zeros(4))[..., 8:]

    # ------------------------------------------------------------ eqs 19-20
    def linearisation(self, p: ArrayLike, pdot: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """M(x), shape (..., 4), and N(x), shape (..., 4, 4), of eq 19.

        yddot = M + N [u1, u2, phi1dot, phi2dot] for the outputs y = (x, y, phi, delta).
        """
        p, pdot = np.asarray(p, dtype=float), np.asarray(pdot, dtype=float)
        geo = self._geometry(p)
        b, _, _, x, y, d = geo[:6]
        m3 = m_entries(b, x, y, d, pdot[..., X], pdot[..., Y], pdot[..., PHI], pdot[..., DELTA])
        lead = np.broadcast_shapes(p.shape, pdot.shape)[:-1]
        m = np.zeros((*lead, 4))
        m[..., :3] = np.stack(np.broadcast_arrays(*m3), axis=-1)
        n = np.empty((*lead, 4, 4))
        n[..., :, :2] = np.stack(np.broadcast_arrays(*g_entries(*geo)), axis=-1).reshape(
            (*lead, 4, 2)
        )
        steer = n_steer_entries(*geo, pdot[..., TH1], pdot[..., TH2])
        n[..., :, 2:] = np.stack(np.broadcast_arrays(*steer), axis=-1).reshape((*lead, 4, 2))
        return m, n

    def linearisation_inverse(self, p: ArrayLike, pdot: ArrayLike) -> FloatArray:
        """Closed-form N^-1(x), shape (..., 4, 4) (eq 20, erratum 7 simplified).

        A zero rolling speed gives inf/nan, as IEEE arithmetic does: the controller checks.
        """
        p, pdot = np.asarray(p, dtype=float), np.asarray(pdot, dtype=float)
        ent = np.broadcast_arrays(
            *n_inverse_entries(*self._geometry(p), pdot[..., TH1], pdot[..., TH2])
        )
        ni = np.zeros((*ent[0].shape, 4, 4))
        slots = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (1, 3),
                 (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2), (3, 3)]  # fmt: skip
        for (i, j), value in zip(slots, ent, strict=True):
            ni[..., i, j] = value
        return ni

    # ------------------------------------------------------------------ eq 17
    def state_derivative(self, state: ArrayLike, u: ArrayLike) -> FloatArray:
        """xdot of the 16-state model (eq 17): [pdot; C(p, pdot) + B(p) u], shape (..., 16)."""
        state, u = np.asarray(state, dtype=float), np.asarray(u, dtype=float)
        p, pdot = state[..., :N_COORDS], state[..., N_COORDS:]
        geo = self._geometry(p)
        top = eq17_top(
            geo[0], geo[1], geo[2],
            tuple(p[..., i] for i in range(N_COORDS)),
            tuple(pdot[..., i] for i in range(N_COORDS)),
            u[..., 0], u[..., 1], *geo[6:],
        )  # fmt: skip
        lead = np.broadcast_shapes(state.shape[:-1], u.shape[:-1])
        out = np.empty((*lead, 2 * N_COORDS))
        out[..., :N_COORDS] = pdot
        out[..., N_COORDS : N_COORDS + 4] = np.stack(np.broadcast_arrays(*top), axis=-1)
        out[..., N_COORDS + 4 :] = u
        return out


# ------------------------------------------------------------------------- the reference
@dataclass(frozen=True)
class Reference:
    """The task every controller is given (docs/model.md correction 15): x_d, phi_d, delta_d
    constant (a step at t = 0) and y_d(t) = y0 + V t. It belongs to the scenario, not to a
    controller: the loop records it and the summary measures errors against it whichever
    controller runs."""

    x_m: float = 0.0
    y0_m: float = 0.0
    speed_m_s: float = 0.5
    phi_rad: float = 0.0
    delta_m: float = 5e-6

    def __post_init__(self) -> None:
        for name in ("x_m", "y0_m", "speed_m_s", "phi_rad", "delta_m"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"reference.{name} must be finite, got {getattr(self, name)!r}")
        if self.speed_m_s <= 0.0:
            raise ConfigError(f"reference.speed_m_s must be > 0, got {self.speed_m_s!r}")

    def at(self, time_s: ArrayLike) -> FloatArray:
        """(x_d, y_d, phi_d, delta_d) at the given time(s), shape (..., 4)."""
        t = np.asarray(time_s, dtype=float)
        out = np.empty((*t.shape, 4))
        out[..., 0], out[..., 1] = self.x_m, self.y0_m + self.speed_m_s * t
        out[..., 2], out[..., 3] = self.phi_rad, self.delta_m
        return out

    def rates(self) -> tuple[float, float, float, float]:
        """Desired output rates: constant (the accelerations are zero)."""
        return 0.0, self.speed_m_s, 0.0, 0.0
