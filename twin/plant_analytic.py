"""The analytic plant: the paper's model as a simulated mechanism, with or without nip creep.

Two forms, one model:

- `AnalyticPlant`: eq 17, state ``[p (8), pdot (8)]``, input u = wheel accelerations
  (J eta_dot = u, eq 14). The continuous-time closed loop (the controller inside the ODE, as
  the paper simulates it) is composed on it in `twin.closed_loop`.
- `SampledPlant`: the plant a sampled controller drives (`reset`, then `step(u, period)`
  returning a `Measurement`), state ``[p (8), eta (4)]``; the sheet's rates are computed from
  the wheels, not integrated, so the state stays on the constraint manifold exactly. Without
  creep its rates are eq 13 (pdot = G(p) eta), whose derivative is eq 17. With
  ``[analytic] creep = "linear"`` each nip follows the twin's creep law (`CreepLaw`): the sheet
  material under nip k moves at the wheel's surface velocity plus the slip
  ``-V_k (F_a / K_along j_k + F_c / K_across i_k)``, F the traction the nip must supply, for
  as long as F stays inside the cone mu N (beyond it the nip slides and this model has no
  answer: the run stops, naming the nip).

The traction the nips must supply is what holds the sheet: the ruck's push P(delta) across the
nips (the heavy-elastica ruck, `twin.contact_theory.ruck`: P ~ delta^(-2/7); a stretched sheet
pulls back elastically), the platen drag, and the sheet's inertia at the no-slip model's
accelerations (slip is a small correction to them). The sheet is one rigid body for its
inertia; the push splits equally and oppositely between the nips, the rest so that the forces
and the moment balance.

The command is a value handed in by the loop; this module imports no controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from twin.config import InitialState, Scenario
from twin.contact_theory import bending_rigidity_n_m, ruck
from twin.errors import ConfigError, SimulationError
from twin.integrate import rk4_step
from twin.kernel import jit_kernels
from twin.model import (
    DELTA,
    PHI,
    PHI1,
    PHI2,
    BuckleConvention,
    NipModel,
    X,
    Y,
    eq17_top,
    sheet_rates,
)

jit_kernels()  # the kernels these compiled functions call, told to numba

FloatArray = NDArray[np.float64]
N_STATE = 16
#: The sampled plant's state: p (8) and eta (4).
N_SAMPLED = 12
GRAVITY_M_S2 = 9.81

#: Status codes of the compiled plant kernel.
OK, NIP1_SLIDES, NIP2_SLIDES, COLLAPSED, NON_FINITE = 0, 1, 2, 3, 4


class AnalyticPlant:
    """Eq 17 for one mechanism and buckle convention."""

    def __init__(self, model: NipModel) -> None:
        self.model = model

    def initial_state(self, initial: InitialState) -> FloatArray:
        """[p, pdot] at t = 0: wheels unsteered (phi_k = phi_k_dot = 0) and rolling at V/r.

        pdot = G(p) eta (eq 13), so the state starts on the constraint manifold.
        """
        p = np.zeros(8)
        p[X], p[Y], p[PHI], p[DELTA] = initial.x_m, initial.y_m, initial.phi_rad, initial.delta_m
        w = initial.speed_m_s / self.model.wheel_radius_m
        pdot = self.model.velocities(p, np.array([w, w, 0.0, 0.0]))
        return np.concatenate([p, pdot])

    def derivative(self, state: FloatArray, u: FloatArray) -> FloatArray:
        return self.model.state_derivative(state, u)

    def step(self, state: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Advance by dt with u held (a sampled-data loop): one classical RK4 step of eq 17.

        Without the controller in the loop eq 17 is not stiff: its time scales are those of
        the wheel motion, so one RK4 step per control period is accurate.
        """
        return rk4_step(lambda _t, x: self.derivative(x, u), 0.0, state, dt)


# ------------------------------------------------------------------------------ creep law
@dataclass(frozen=True)
class CreepLaw:
    """The nips' linear creep law and what loads them, for the analytic plant (SI)."""

    k_along_n: float  # K along the heading, N per unit creepage
    k_across_n: float  # ... across it
    cone_n: float  # mu N
    push_coefficient: float  # P(delta) = push_coefficient * delta^(-2/7), delta > 0 (N m^(2/7))
    stretch_n_m: float  # a stretched sheet's pull, E t L / (2 b), N/m
    mass_kg: float
    inertia_kg_m2: float  # about the sheet's centroid
    centroid_behind_m: float  # the centroid this far behind C along the sheet's axis
    drag_n: float

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> CreepLaw:
        sh, ct = scenario.sheet, scenario.contact
        rigidity = bending_rigidity_n_m(sh.youngs_modulus_pa, sh.thickness_m, sh.poisson_ratio)
        weight = sh.grammage_g_m2 * 1e-3 * GRAVITY_M_S2
        at = 1e-6  # P ~ delta^(-2/7) exactly (small-slope ruck): the coefficient from one point
        push = ruck(at, rigidity, weight, sh.length_m).push_n * at ** (2.0 / 7.0)
        mass = sh.grammage_g_m2 * 1e-3 * sh.width_m * sh.length_m
        along, across = ct.creep_coefficients_n()
        return cls(
            k_along_n=along,
            k_across_n=across,
            cone_n=ct.cone_n,
            push_coefficient=push,
            stretch_n_m=sh.youngs_modulus_pa
            * sh.thickness_m
            * sh.length_m
            / (2.0 * scenario.mechanism.nip_half_span_m),
            mass_kg=mass,
            inertia_kg_m2=mass * (sh.width_m**2 + sh.length_m**2) / 12.0,
            centroid_behind_m=sh.length_m / 2.0 - sh.reference_from_leading_edge_m,
            drag_n=ct.platen_drag_n,
        )

    def push_n(self, delta_m: float) -> float:
        return float(_push(self.push_coefficient, self.stretch_n_m, delta_m))

    def fastest_rate(self, speed_m_s: float) -> float:
        """An upper bound (1/s) on the creep's own time constant inside the cone: the buckle
        drains at 2 V P(delta) / K, so its rate constant is 2 V |dP/ddelta| / K, largest where
        P reaches the cone (or for the stretched sheet)."""
        delta_cone = (self.push_coefficient / self.cone_n) ** 3.5
        slope = max(self.stretch_n_m, 2.0 / 7.0 * self.cone_n / delta_cone)
        return 2.0 * speed_m_s * slope / min(self.k_along_n, self.k_across_n)


@register_jitable
def _push(coefficient, stretch, d):
    """The ruck's push across the nips (N, > 0 pushes them apart); negative: a stretched sheet."""
    if d > 0.0:
        return coefficient * d ** (-2.0 / 7.0)
    return stretch * d


@register_jitable
def sampled_rates(params, s, u, out, slip):
    """d/dt of the sampled plant's state s = [p (8), eta (4)] under u; writes the slip of each
    nip (world x, y per nip) into slip (4,); returns a status (OK, a sliding nip, ...).

    params (`SampledPlant.params`): b, r, sigma, creep (0/1), K_along, K_across, mu N,
    push coefficient, stretch, mass, inertia, centroid offset, drag.
    """
    b, r, sg = params[0], params[1], params[2]
    x, y, phi, d = s[X], s[Y], s[PHI], s[DELTA]
    if not 2.0 * b + d > 0.0:
        return COLLAPSED
    w1, w2 = s[8], s[9]
    c1, s1 = math.cos(s[PHI1]), math.sin(s[PHI1])
    c2, s2 = math.cos(s[PHI2]), math.sin(s[PHI2])
    v1x, v1y, v2x, v2y = r * w1 * s1, r * w1 * c1, r * w2 * s2, r * w2 * c2
    for i in range(4):
        slip[i] = 0.0
    status = OK
    if params[3] > 0.0:
        k_al, k_ac, cone = params[4], params[5], params[6]
        mass, inertia, e, drag = params[9], params[10], params[11], params[12]
        # The no-slip rates and accelerations (eqs 13, 17) for the sheet's inertia.
        g = sheet_rates(sg, x, y, d, -b, 0.0, b, v1x, v1y, v2x, v2y)
        p = (x, y, phi, d, s[4], s[5], s[6], s[7])
        pdot = (g[0], g[1], g[2], g[3], w1, w2, s[10], s[11])
        acc = eq17_top(b, r, sg, p, pdot, u[0], u[1], c1, s1, c2, s2)
        sp, cp = math.sin(phi), math.cos(phi)
        gx, gy = e * sp, -e * cp  # centroid minus C
        ax = acc[0] - acc[2] * gy - g[2] * g[2] * gx
        ay = acc[1] + acc[2] * gx - g[2] * g[2] * gy
        speed = math.hypot(g[0], g[1])
        tx, ty = mass * ax, mass * ay  # the traction the nips supply in all
        if drag > 0.0 and speed > 0.0:
            tx += drag * g[0] / speed
            ty += drag * g[1] / speed
        torque = inertia * acc[2] + (x + gx) * ty - (y + gy) * tx
        push = _push(params[7], params[8], d)
        forces = (
            0.5 * tx + push,
            0.5 * (ty - torque / b),
            0.5 * tx - push,
            0.5 * (ty + torque / b),
        )
        for k in range(2):
            ck, sk, wk = (c1, s1, w1) if k == 0 else (c2, s2, w2)
            fx, fy = forces[2 * k], forces[2 * k + 1]
            f_al = fx * sk + fy * ck  # along j_k = (sin, cos)
            f_ac = fx * ck - fy * sk  # across i_k = (cos, -sin)
            if f_al * f_al + f_ac * f_ac > cone * cone and status == OK:
                status = NIP1_SLIDES + k
            v = r * abs(wk)
            ca, cc = -v * f_al / k_al, -v * f_ac / k_ac
            slip[2 * k] = ca * sk + cc * ck
            slip[2 * k + 1] = ca * ck - cc * sk
    rates = sheet_rates(sg, x, y, d, -b, 0.0, b, v1x + slip[0], v1y + slip[1],
                        v2x + slip[2], v2y + slip[3])  # fmt: skip
    for i in range(4):
        out[i] = rates[i]
        out[4 + i] = s[8 + i]
        out[8 + i] = u[i]
    return status


@register_jitable
def sampled_advance(params, s, u, period, n_sub):
    """s advanced in place over `period` with u held: n_sub classical RK4 steps. Returns
    (status, substep reached); on a non-OK status s holds the last good substep."""
    n = s.shape[0]
    h = period / n_sub
    k = np.empty((4, n))
    stage = np.empty(n)
    scratch = np.empty(4)
    for i in range(n_sub):
        for j in range(4):
            if j == 0:
                stage[:] = s
            else:
                a = 0.5 if j < 3 else 1.0
                for m in range(n):
                    stage[m] = s[m] + a * h * k[j - 1, m]
            status = sampled_rates(params, stage, u, k[j], scratch)
            if status != OK:
                return status, i
        for m in range(n):
            s[m] += h / 6.0 * (k[0, m] + 2.0 * (k[1, m] + k[2, m]) + k[3, m])
            if not math.isfinite(s[m]):
                return NON_FINITE, i
    return OK, n_sub  # the end state is checked when it is measured


@numba.njit(cache=True)
def _advance(params, s, u, period, n_sub):
    return sampled_advance(params, s, u, period, n_sub)


@numba.njit(cache=True)
def _rates(params, s, u, slip):
    out = np.empty(s.shape[0])
    status = sampled_rates(params, s, u, out, slip)
    return out, status


@dataclass(frozen=True)
class Measurement:
    """What the sampled analytic plant reports: time, p, pdot and each nip's slip (2, 2)
    (world x, y; zero without creep)."""

    time_s: float
    p: FloatArray
    pdot: FloatArray
    slip_m_s: FloatArray


class SampledPlant:
    """The analytic model as a plant for a sampled controller (see the module docstring);
    the loop's `Plant` (`twin.loop`)."""

    name = "analytic"

    def __init__(self, scenario: Scenario, convention: BuckleConvention | None = None) -> None:
        self.scenario = scenario
        self.model = scenario.model(convention)
        self.creep = (
            CreepLaw.from_scenario(scenario) if scenario.analytic.creep == "linear" else None
        )
        if self.creep is not None and self.model.convention is not BuckleConvention.MATERIAL:
            raise ConfigError(
                "analytic.creep = 'linear' needs analytic.buckle_convention = 'material': the "
                "creep law is a material balance (a nip creeping outwards drains the buckle), "
                "which the printed sign of eq 12 inverts"
            )
        cr = self.creep
        self.params = np.array([
            self.model.nip_half_span_m, self.model.wheel_radius_m, self.model.sigma,
            0.0 if cr is None else 1.0,
            *((1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) if cr is None else (
                cr.k_along_n, cr.k_across_n, cr.cone_n, cr.push_coefficient, cr.stretch_n_m,
                cr.mass_kg, cr.inertia_kg_m2, cr.centroid_behind_m, cr.drag_n)),
        ])  # fmt: skip
        self.state = np.zeros(N_SAMPLED)
        self.time_s = 0.0
        self._u = np.zeros(4)
        self._slip = np.zeros(4)
        self._steps = 0

    def substeps(self, period_s: float) -> int:
        """RK4 substeps per period: at most `analytic.step_s` long, and (with creep) short
        enough for the creep's own time constant (h x rate <= 1, well inside RK4's 2.8)."""
        n = math.ceil(period_s / self.scenario.analytic.step_s - 1e-9)
        if self.creep is not None:
            n = max(
                n, math.ceil(period_s * self.creep.fastest_rate(self.scenario.initial.speed_m_s))
            )
        return max(n, 1)

    def reset(self) -> Measurement:
        """t = 0: the sheet as `[initial]`, the wheels rolling at V/r. With creep the sheet
        starts buckled by `sheet.initial_buckle_m`, like the twin's, and with
        `contact.start = "rolling-equilibrium"` the wheels toed in by asin(P / K_across)."""
        ini, s = self.scenario.initial, np.zeros(N_SAMPLED)
        s[X], s[Y], s[PHI], s[DELTA] = ini.x_m, ini.y_m, ini.phi_rad, ini.delta_m
        s[8] = s[9] = ini.speed_m_s / self.model.wheel_radius_m
        if self.creep is not None:
            s[DELTA] = self.scenario.sheet.initial_buckle_m
            if self.scenario.contact.start == "rolling-equilibrium":
                ratio = self.creep.push_n(s[DELTA]) / self.creep.k_across_n
                if abs(ratio) >= 1.0:
                    raise ConfigError(
                        f"contact.start = 'rolling-equilibrium': the initial buckle pushes the "
                        f"nips with {ratio * self.creep.k_across_n:.3g} N, more than "
                        f"creep_coefficient_across_n = {self.creep.k_across_n:.4g} N can "
                        f"balance by steering"
                    )
                s[PHI1], s[PHI2] = math.asin(ratio), -math.asin(ratio)
        self.state, self.time_s, self._u, self._steps = s, 0.0, np.zeros(4), 0
        _, status = _rates(self.params, self.state, self._u, self._slip)
        if status in (NIP1_SLIDES, NIP2_SLIDES):
            raise ConfigError(
                f"analytic.creep = 'linear': at t = 0 nip {status} must already hold more than "
                f"its cone mu N = {self.creep.cone_n if self.creep else math.nan:.3g} N (the "
                f"initial buckle's push is {self.creep.push_n(s[DELTA]) if self.creep else 0:.3g} "
                f"N): the creep law cannot start from a sliding nip"
            )
        return self._measure(0.0)

    def step(self, u: FloatArray, period_s: float) -> Measurement:
        """Advance one control period with u held; a sliding nip or a collapsed sheet raises
        `SimulationError` (the state stays at the last good substep)."""
        self._u = np.asarray(u, dtype=float).copy()
        n_sub = self.substeps(period_s)
        status, done = _advance(self.params, self.state, self._u, period_s, n_sub)
        if status != OK:
            self._raise(int(status), self.time_s + period_s * done / n_sub)
        self._steps += 1
        self.time_s = self._steps * period_s  # as the compiled loop counts it (twin.closed_loop)
        return self._measure(self.time_s)

    def start(self) -> Measurement:
        return self.reset()

    def sample(self, measurement: Measurement, scene: bool) -> dict[str, Any]:
        """A rigid, flat sheet: its section at the nip line, for a scene."""
        if not scene:
            return {}
        return {"section": flat_section(measurement.p, self.scenario.sheet.width_m)}

    def finish(self, rows: dict[str, list[Any]], wall_s: float) -> None:
        """The analytic plant keeps no record of its own."""
        return None

    def _measure(self, time_s: float) -> Measurement:
        rates, status = _rates(self.params, self.state, self._u, self._slip)
        if status != OK:
            self._raise(int(status), time_s)
        s = self.state
        p = s[:8].copy()
        pdot = np.concatenate([rates[:4], s[8:12]])
        return Measurement(time_s, p, pdot, self._slip.reshape(2, 2).copy())

    def _raise(self, status: int, time_s: float) -> None:
        raise self.error(status, time_s)

    def error(self, status: int, time_s: float) -> SimulationError:
        """The error of a plant status (`sampled_rates`: a sliding nip, a collapse, ...)."""
        if status in (NIP1_SLIDES, NIP2_SLIDES):
            cone = self.creep.cone_n if self.creep else math.nan
            return SimulationError(
                f"nip {status} slides: the traction it must supply exceeds the cone mu N = "
                f"{cone:.3g} N (the analytic creep law holds only inside the cone; the twin "
                f"resolves sliding)",
                time_s=time_s,
            )
        if status == COLLAPSED:
            return SimulationError(
                "delta reached -2b: the sheet between the nips has no length left", time_s=time_s
            )
        return SimulationError("the analytic plant's state became non-finite", time_s=time_s)


def flat_section(p: FloatArray, width_m: float) -> FloatArray:
    """(2, 3) where a flat, rigid sheet at pose p crosses the nip line (world y = 0)."""
    x, y, phi = float(p[0]), float(p[1]), float(p[2])
    c, s = math.cos(phi), math.sin(phi)
    # Points C + a (c, s) + t (-s, c) with y = 0 at a = -W/2 and a = +W/2.
    out = np.zeros((2, 3))
    for k, a in enumerate((-width_m / 2.0, width_m / 2.0)):
        t = -(y + a * s) / c
        out[k, :2] = x + a * c - t * s, 0.0
    return out
