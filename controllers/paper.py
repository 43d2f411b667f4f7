"""The paper's controller: feedback linearisation (eqs 20-21) plus Dynamic Surface Control
(eqs 22-25), with the reference trajectory of docs/model.md's correction 15 and the DSC start
of its correction 16.

A pure object: it maps an observation (time, p, pdot; eta = pdot[4:8]) and the DSC filter
state to commands. It never touches a simulator. Two ways to use it:

- sampled, through the controller interface (`controllers.interface`): ``reset(obs)`` starts
  the filter (docs/model.md, correction 16), ``step(obs, period_s)`` returns the command to hold and
  advances the filter exactly over the period, as a controller running at a fixed rate would.
  Its signals: v (eq 21), steer_rate_unfiltered (phibar_dot, eq 20), steer_rate_filtered
  (z, eq 24), filter_rate (dz/dt over the period) and surface (S, eq 22).
- continuous time (`PaperController.evaluate`): the filter state z = (phi1d_dot, phi2d_dot) is
  part of the closed-loop ODE; `LawOutput.filter_rate` is its derivative (eq 24). This is the
  paper's own simulation (`[analytic] loop = "continuous"`).

Parameters (the `[controller]` table): k, q (4 each: damping and stiffness of x, y, phi,
delta), tau_s (2: DSC filter time constants, s) and c (2: surface gains, 1/s); defaults Sec. IV.

The loop law, with ~ = reference - actual (Sec. III):
    v_i = ydd_d,i + k_i ytilde_dot_i + q_i ytilde_i                                   (eq 21)
    [u1, u2, phibar1_dot, phibar2_dot] = N^-1(x) (v - M(x))                          (eq 20)
    tau_k z_k_dot + z_k = phibar_k_dot,  z_k(0) = phibar_k_dot(0)                      (eq 24)
    S_k = z_k - phi_k_dot                                                             (eq 22)
    u_{2+k} = (phibar_k_dot - z_k) / tau_k + C_k S_k                                  (eq 25)
(errata 10-12: C2 and S2 in the second channel; "phibar" are rates.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

import numpy as np
from msgspec import Meta
from numpy.typing import ArrayLike, NDArray

from controllers.interface import Command, KernelSpec, Observation
from twin.core.errors import ConfigError, SimulationError, SingularControlError
from twin.core.kernel import kernel
from twin.core.model import (
    DELTA,
    PHI,
    PHI1,
    PHI2,
    TH1,
    TH2,
    NipModel,
    Num,
    Reference,
    X,
    Y,
    apply_n_inverse,
    m_entries,
    n_inverse_entries,
)  # fmt: skip
from twin.core.schema import Positive, Table, convert

FloatArray = NDArray[np.float64]

#: Below this rolling surface speed (m/s) N(x) is treated as singular. det N is proportional
#: to th1dot th2dot, and the steering-rate rows of N^-1 scale as 1 / (r thdot): at 1 nm/s they
#: would amplify a 1 m/s^2 demand into 1e9 rad/s, which no actuator or integrator survives.
MIN_ROLLING_SPEED_M_S = 1e-9


#: Lists of 4 (one per output) and 2 (one per steering channel) finite gains > 0.
Gains4 = Annotated[tuple[Positive, ...], Meta(min_length=4, max_length=4)]
Gains2 = Annotated[tuple[Positive, ...], Meta(min_length=2, max_length=2)]


class PaperGains(Table, frozen=True):
    """`[controller]` of the paper's law: the gains of Sec. IV. k (damping), q (stiffness) per
    output (x, y, phi, delta); tau_s (DSC filter time constants) and c (surface gains C1, C2)
    per steering channel."""

    k: Gains4 = (60.0, 60.0, 60.0, 600.0)
    q: Gains4 = (900.0, 900.0, 900.0, 90000.0)
    tau_s: Gains2 = (1e-4, 1e-4)
    c: Gains2 = (1000.0, 1000.0)


@dataclass(frozen=True)
class LawOutput:
    """The continuous-time law's outputs (`PaperController.evaluate`), with the observation's
    leading (batch) axes."""

    u: FloatArray  # (..., 4) wheel accelerations [th1dd, th2dd, phi1dd, phi2dd], rad/s^2
    v: FloatArray  # (..., 4) outer-loop accelerations of (x, y, phi, delta), eq 21
    steer_rate_unfiltered: FloatArray  # (..., 2) phibar_k_dot from eq 20, rad/s
    steer_rate_filtered: FloatArray  # (..., 2) z_k = phi_kd_dot, eq 24, rad/s
    filter_rate: FloatArray  # (..., 2) dz_k/dt, eq 24, rad/s^2
    surface: FloatArray  # (..., 2) S_k = z_k - phi_k_dot, eq 22, rad/s
    reference: FloatArray  # (..., 4) (x_d, y_d, phi_d, delta_d)

    def signals(self) -> dict[str, FloatArray]:
        """The diagnostics a sampled step reports, under the same names."""
        return {
            "v": self.v,
            "steer_rate_unfiltered": self.steer_rate_unfiltered,
            "steer_rate_filtered": self.steer_rate_filtered,
            "filter_rate": self.filter_rate,
            "surface": self.surface,
        }


def crossing_error(wheel: int, speed: float, time_s: float) -> SingularControlError:
    """A wheel's rolling rate changed sign between two samples (it crossed N's singularity)."""
    return singular_error(wheel, f"th{wheel}dot crossed zero (now {speed:.3g} rad/s)", time_s)


def singular_error(wheel: int, what: str, time_s: float) -> SingularControlError:
    """The error for a wheel whose rolling speed is zero (or crossed it): N(x) is singular."""
    return SingularControlError(
        f"wheel {wheel} rolling speed {what}: N(x) is singular (det N ~ th1dot th2dot), the "
        f"linearising controller cannot act",
        time_s=time_s,
    )


@kernel
def paper_law(params: Sequence[float], t: Num, p: Any, pdot: Any,
              z1: Num, z2: Num, c1: Num, s1: Num, c2: Num, s2: Num,
              a1: Num = 0.0, a2: Num = 0.0, a3: Num = 0.0,
              a4: Num = 0.0) -> tuple[Num, ...]:  # fmt: skip
    """The control law as a kernel on floats or arrays (see `twin.core.model`); no checks.

    params: `PaperController.params`; p, pdot: the 8 coordinates and rates; z1, z2: the DSC
    filter state; c_k, s_k: cos and sin of the steering angles; a1..a4: accelerations added
    to eq 21's v (zero for the paper's law; `controllers.creep_robust` puts its creep damping
    and integral terms there). Returns (u1, u2, u3, u4, v1, v2, v3, v4, phibar1_dot,
    phibar2_dot, z1_dot, z2_dot, S1, S2, x_d, y_d, phi_d, delta_d). The caller must make sure
    both wheels roll (N is singular otherwise).
    """
    # Indexed one by one (not unpacked) so that params may be a tuple or a numpy array.
    b, r, sg = params[0], params[1], params[2]
    k1, k2, k3, k4 = params[3], params[4], params[5], params[6]
    q1, q2, q3, q4 = params[7], params[8], params[9], params[10]
    tau1, tau2, cc1, cc2 = params[11], params[12], params[13], params[14]
    x_d, y0, speed, phi_d, delta_d = params[15], params[16], params[17], params[18], params[19]
    y_d = y0 + speed * t  # docs/model.md correction 15: y_d = y0 + V t; x_d, phi_d, delta_d fixed
    # eq 21; the reference's accelerations are zero and only y_d moves (at V)
    v1 = k1 * (0.0 - pdot[X]) + q1 * (x_d - p[X]) + a1
    v2 = k2 * (speed - pdot[Y]) + q2 * (y_d - p[Y]) + a2
    v3 = k3 * (0.0 - pdot[PHI]) + q3 * (phi_d - p[PHI]) + a3
    v4 = k4 * (0.0 - pdot[DELTA]) + q4 * (delta_d - p[DELTA]) + a4
    x, y, d = p[X], p[Y], p[DELTA]
    m1, m2, m3 = m_entries(b, x, y, d, pdot[X], pdot[Y], pdot[PHI], pdot[DELTA])
    ni = n_inverse_entries(b, r, sg, x, y, d, c1, s1, c2, s2, pdot[TH1], pdot[TH2])
    u1, u2, pb1, pb2 = apply_n_inverse(ni, v1 - m1, v2 - m2, v3 - m3, v4)  # eq 20
    zd1 = (pb1 - z1) / tau1  # eq 24
    zd2 = (pb2 - z2) / tau2
    sf1 = z1 - pdot[PHI1]  # eq 22
    sf2 = z2 - pdot[PHI2]
    u3 = zd1 + cc1 * sf1  # eq 25
    u4 = zd2 + cc2 * sf2
    return (u1, u2, u3, u4, v1, v2, v3, v4, pb1, pb2, zd1, zd2, sf1, sf2,
            x_d, y_d, phi_d, delta_d)  # fmt: skip


@kernel
def sampled_law(params: Sequence[float], t: float, p: Any, pdot: Any,
                z1: float, z2: float, period: float,
                a1: float, a2: float, a3: float, a4: float) -> tuple[float, ...]:  # fmt: skip
    """One sampled update of the law (floats; the same arithmetic in Python and compiled).

    The DSC filter is a first-order lag driven by phibar held over the period, so it is
    advanced exactly: z+ = phibar + (z - phibar) exp(-T / tau). The steering inputs use the
    filter's *average* rate over the period, (z+ - z) / T, in place of the instantaneous
    (phibar - z) / tau of eq 25: held for a period longer than tau, the instantaneous rate
    would drive phi_k_dot past z by (T / tau - 1 + exp(-T / tau)) times the filter's gap every
    period (a 14 % overshoot at T = 2 tau), which the surface loop then has to undo. With the
    average, phi_k_dot lands on z at each sample.

    Returns (u1, u2, u3, u4, z1+, z2+, v1..v4, phibar1_dot, phibar2_dot, rate1, rate2, S1, S2).
    """
    c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
    c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
    law = paper_law(params, t, p, pdot, z1, z2, c1, s1, c2, s2, a1, a2, a3, a4)
    pb1, pb2 = law[8], law[9]
    z1n = pb1 + (z1 - pb1) * math.exp(-period / params[11])
    z2n = pb2 + (z2 - pb2) * math.exp(-period / params[12])
    rate1, rate2 = (z1n - z1) / period, (z2n - z2) / period
    u3 = rate1 + params[13] * law[12]
    u4 = rate2 + params[14] * law[13]
    return (law[0], law[1], u3, u4, z1n, z2n, law[4], law[5], law[6], law[7], pb1, pb2,
            rate1, rate2, law[12], law[13])  # fmt: skip


def check_period(period_s: float) -> None:
    if not (isinstance(period_s, float | int) and math.isfinite(period_s) and period_s > 0.0):
        raise ConfigError(f"control period must be a finite number > 0, got {period_s!r}")


class PaperController:
    """Feedback linearisation + DSC on the outputs (x, y, phi, delta), Sec. III."""

    kind = "paper"
    #: The declaration of `[controller]`'s other keys, with their defaults.
    Parameters: ClassVar[type[PaperGains]] = PaperGains
    #: The compiled law this class's `step` is (`kernel`), and the signals it records.
    compiled_law: ClassVar[str] = "paper"
    SIGNALS: ClassVar[tuple[tuple[str, int], ...]] = (
        ("v", 4), ("steer_rate_unfiltered", 2), ("steer_rate_filtered", 2),
        ("filter_rate", 2), ("surface", 2),
    )  # fmt: skip

    def __init__(self, model: NipModel, reference: Reference, **params: Any) -> None:
        self.model = model
        self.gains = convert(params, self.Parameters, "controller")
        self.reference = reference
        self.z = np.zeros(2)
        self._speeds = (0.0, 0.0)
        self._start()

    # Subclasses (controllers.creep_robust) add parameters (`Parameters`), state and terms on v
    # through these hooks.
    def _start(self) -> None:
        """Set up the subclass's own state from `self.gains`."""

    def check_rolling(self, t: Num, w1: Num, w2: Num) -> None:
        """Raise `SingularControlError` (or `SimulationError` for nan) unless both wheels roll."""
        r = self.model.wheel_radius_m
        for wheel, w in ((1, w1), (2, w2)):
            if isinstance(w, float):  # the closed loop's hot path: no numpy call
                if r * abs(w) >= MIN_ROLLING_SPEED_M_S:
                    continue
                speed, when = w, t
            else:
                bad = ~(r * np.abs(w) >= MIN_ROLLING_SPEED_M_S)  # also catches nan
                if not bad.any():
                    continue
                first = int(np.flatnonzero(bad.ravel())[0])
                speed = float(np.ravel(w)[first])
                when = float(np.broadcast_to(t, bad.shape).ravel()[first])
            if not math.isfinite(speed):
                raise SimulationError(
                    f"wheel {wheel} rolling speed th{wheel}dot is {speed}: the closed loop "
                    f"diverged",
                    time_s=float(when),
                )
            raise singular_error(wheel, f"th{wheel}dot = {speed:.3g} rad/s", float(when))

    def kernel(self) -> KernelSpec | None:
        """The law as a compiled loop runs it (`controllers.interface.KernelSpec`), for the
        class that declares `compiled_law` itself: a subclass that does not (a user's, which
        may change `step`) is run by calling it."""
        if "compiled_law" not in type(self).__dict__:
            return None
        return KernelSpec(
            law=self.compiled_law, params=self.params, extra=self._kernel_extra(),
            state_sizes={"z": 2, "last_rates": 2, **self._kernel_state()},
            signals=self.SIGNALS,
        )  # fmt: skip

    def _kernel_extra(self) -> tuple[float, ...]:
        """A subclass's own parameter tuple for its compiled law."""
        return ()

    def _kernel_state(self) -> dict[str, int]:
        """A subclass's own state for its compiled law: name -> size."""
        return {}

    @property
    def params(self) -> tuple[float, ...]:
        """The flat parameter tuple `paper_law` takes: geometry, gains, reference."""
        md, g, ref = self.model, self.gains, self.reference
        return (
            md.nip_half_span_m, md.wheel_radius_m, md.sigma,
            *g.k, *g.q, *g.tau_s, *g.c,
            ref.x_m, ref.y0_m, ref.speed_m_s, ref.phi_rad, ref.delta_m,
        )  # fmt: skip

    def law(self, t: Num, p: Sequence[Num], pdot: Sequence[Num], z1: Num, z2: Num,
            c1: Num, s1: Num, c2: Num, s2: Num) -> tuple[Num, ...]:  # fmt: skip
        """`paper_law` with this controller's parameters, after checking N is regular.

        Raises `SingularControlError` when a wheel's rolling speed is (nearly) zero.
        """
        self.check_rolling(t, pdot[TH1], pdot[TH2])
        return paper_law(self.params, t, p, pdot, z1, z2, c1, s1, c2, s2)

    def evaluate(self, t: Num, p: ArrayLike, pdot: ArrayLike, z: ArrayLike) -> LawOutput:
        """The continuous-time law at (t, p, pdot) with DSC filter state z (..., 2).

        t may be an array matching the leading axes (a whole trajectory evaluated at once).
        """
        p, pdot, z = (np.asarray(a, dtype=float) for a in (p, pdot, z))
        if p.ndim == pdot.ndim == z.ndim == 1 and np.ndim(t) == 0:
            # One state (a sampled loop): Python floats are ~20x faster than 0-d arrays.
            pl, pdl = p.tolist(), pdot.tolist()
            out = self.law(
                float(t), pl, pdl, float(z[0]), float(z[1]),
                math.cos(pl[PHI1]), math.sin(pl[PHI1]), math.cos(pl[PHI2]), math.sin(pl[PHI2]),
            )  # fmt: skip
            e = np.array(out)
            lead: tuple[int, ...] = ()
        else:
            phi1, phi2 = p[..., PHI1], p[..., PHI2]
            out = self.law(
                t, [p[..., i] for i in range(8)], [pdot[..., i] for i in range(8)],
                z[..., 0], z[..., 1], np.cos(phi1), np.sin(phi1), np.cos(phi2), np.sin(phi2),
            )  # fmt: skip
            lead = np.broadcast_shapes(p.shape[:-1], pdot.shape[:-1], z.shape[:-1])
            e = np.stack([np.broadcast_to(np.asarray(a, dtype=float), lead) for a in out], axis=-1)
        return LawOutput(
            u=e[..., 0:4],
            v=e[..., 4:8],
            steer_rate_unfiltered=e[..., 8:10],
            steer_rate_filtered=np.broadcast_to(z, (*lead, 2)).copy(),
            filter_rate=e[..., 10:12],
            surface=e[..., 12:14],
            reference=e[..., 14:18],
        )

    def initial_filter_state(self, t: float, p: ArrayLike, pdot: ArrayLike) -> FloatArray:
        """docs/model.md correction 16: z_k(0) = phibar_k_dot(0), the filter starts on its input."""
        z_any = np.zeros((*np.shape(p)[:-1], 2))
        return self.evaluate(t, p, pdot, z_any).steer_rate_unfiltered.copy()

    # ------------------------------------------------------------ the controller interface
    def reset(self, observation: Observation) -> None:
        """docs/model.md correction 16: the DSC filter starts on its input, z(0) = phibar_dot(0)."""
        self.z = self.initial_filter_state(observation.time_s, observation.p, observation.pdot)
        self._speeds = (float(observation.pdot[TH1]), float(observation.pdot[TH2]))

    def step(self, observation: Observation, period_s: float) -> Command:
        """The command to hold for `period_s`; the filter advanced exactly over it
        (`sampled_law`)."""
        check_period(period_s)
        t = float(observation.time_s)
        pdot = observation.pdot
        speeds = (float(pdot[TH1]), float(pdot[TH2]))
        self.check_rolling(t, *speeds)
        for k in range(2):
            # A sign change between samples crossed N's singularity (det N ~ th1dot th2dot).
            if speeds[k] * self._speeds[k] <= 0.0:
                raise crossing_error(k + 1, speeds[k], t)
        self._speeds = speeds
        extra = self._extra_v(observation, period_s)
        z_now = self.z.copy()
        out = sampled_law(
            self.params, t, observation.p.tolist(), pdot.tolist(),
            float(self.z[0]), float(self.z[1]), float(period_s), *extra,
        )  # fmt: skip
        self.z = np.array(out[4:6])
        signals = {
            "v": np.array(out[6:10]),
            "steer_rate_unfiltered": np.array(out[10:12]),
            "steer_rate_filtered": z_now,
            "filter_rate": np.array(out[12:14]),
            "surface": np.array(out[14:16]),
        }
        signals.update(self._extra_signals())
        return Command(u=np.array(out[0:4]), signals=signals)

    def _extra_v(self, observation: Observation, period_s: float) -> tuple[float, ...]:
        """Accelerations added to eq 21's v (none for the paper's law)."""
        return (0.0, 0.0, 0.0, 0.0)

    def _extra_signals(self) -> dict[str, FloatArray]:
        return {}
