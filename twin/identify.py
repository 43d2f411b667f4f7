"""The buckle's dynamics identified on the twin: the ruck's impedance between the nips.

`ruck_impedance` holds the wheels rolling at the rolling equilibrium (`contact.start =
"rolling-equilibrium"`, no controller), toes them in and out by a small multi-sine, and fits
the twin's own measurements (delta, its rate, and the nips' tractions turned into world x) to
the buckle mode of the analytic creep plant (`twin.plant_analytic`):

    (F_1x - F_2x) / 2 - P = M delta'' + c delta' + k (delta - delta_0) + const

on the difference between the excited run and an unexcited one (the same start, so the
equilibrium's slow open-loop drift cancels). The nips' law does not enter: what is fitted is
the sheet's answer to the force the nips put on it. `ruck_mass_factor` and
`ruck_damping_factor` of `[analytic]` are M and c over the ruck theory's quasi-static values
(`twin.contact_theory.ruck_mass_kg`, `ruck_damping_n_s_m`).

Measured on the 45-strip A4 sheet at 5 um, h = 1e-4 s, over 10-140 Hz (`BAND_HZ`, the band of
the closed loops' buckle modes): M = 0.15 of the Rayleigh mass, c = 7.3 times the bending
dissipation, k = 1.47 times the quasi-static slope dP/ddelta (fit 0.985); the same at K = 300 N
(0.14, 7.2, 1.47: the impedance is the sheet's, not the nips') and at h = 5e-5 s (0.15, 7.2,
1.47); at 20 um 0.15, 10, 1.58. It is a distributed impedance (at these rates the excess length
is taken up near the nips before the whole ruck moves), which one mass and one damper fit only
over a band: over 20-280 Hz the same sheet reads 0.13, 10.6, 1.87; at 90 strips 0.24, 5.9,
1.28 (the strips' bending modes in the band move); with the hinges damped 3 times as much,
0.49, 2.1, 1.26. The shipped factors are the 10-140 Hz figures at the default sheet; the
quasi-static push P(delta) stays the ruck law's (the equilibrium is right), so the 1.47 is
left out (the identified k belongs to the band, not to the statics).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from twin.config import Scenario
from twin.config.scenario import CreepMode
from twin.errors import ConfigError
from twin.model import DELTA

#: The sheet fed square and centred, rolling at the rolling equilibrium.
SQUARE = {"initial.x_m": 0.0, "initial.phi_deg": 0.0, "contact.start": "rolling-equilibrium"}
#: The multi-sine's frequencies (Hz) by default: the band of the closed loops' buckle modes.
BAND_HZ = (10.0, 17.5, 25.0, 35.0, 50.0, 70.0, 100.0, 140.0)


@dataclass(frozen=True)
class RuckImpedance:
    """One identification (`ruck_impedance`); SI units."""

    delta_m: float  # the settled buckle it was taken at
    mass_kg: float
    damping_n_s_m: float
    stiffness_n_m: float
    mass_factor: float  # mass_kg over the ruck theory's quasi-static (Rayleigh) mass
    damping_factor: float  # damping over the theory's bending dissipation
    stiffness_factor: float  # stiffness over the quasi-static slope dP/ddelta
    fit: float  # the fraction of the force's variance the fit explains


def ruck_impedance(
    scenario: Scenario,
    amplitude_rad: float = 2e-6,
    duration_s: float = 0.03,
    frequencies_hz: Sequence[float] = BAND_HZ,
) -> RuckImpedance:
    """The twin's ruck impedance for `scenario`'s sheet and nips (module docstring): a toe
    multi-sine of `amplitude_rad` per wheel (summed, scaled to about three times that at its
    peak) over `duration_s`, sampled every control period. Small amplitude and short: open loop the
    buckle is unstable (150 1/s at the default roller), the fit linear only while the
    excitation's own delta stays at nanometres."""
    from twin.config import parse_scenario, with_overrides
    from twin.contact_theory import bending_rigidity_n_m, ruck, ruck_damping_n_s_m, ruck_mass_kg
    from twin.plant_analytic import CreepLaw
    from twin.plant_mujoco import MujocoPlant

    if not (amplitude_rad > 0.0 and duration_s > 0.0 and len(frequencies_hz) > 0):
        raise ConfigError("ruck_impedance needs a positive amplitude, duration and frequencies")
    sc = parse_scenario(
        with_overrides(scenario.source_text, SQUARE),
        origin=f"ruck identification of {scenario.name!r}",
    )
    if sc.contact.creep is not CreepMode.PHYSICAL:
        raise ConfigError("ruck_impedance needs contact.creep = 'physical' (a stated K)")
    h = sc.simulation.control_period_s  # a plant step: the physics' substeps of one period
    n = round(duration_s / h)
    freqs = np.asarray(frequencies_hz, dtype=float)
    phases = np.random.default_rng(1).uniform(0.0, 2.0 * math.pi, len(freqs))

    def run(amplitude: float) -> np.ndarray:
        plant = MujocoPlant(sc)
        m = plant.measure()
        steer = m.p[6:8].copy()
        rates = np.full(2, sc.initial.speed_m_s / sc.mechanism.wheel_radius_m)
        rows = []
        for i in range(n):
            a = amplitude * 3.0 * float(np.sin(2 * math.pi * freqs * i * h + phases).mean())
            plant.hold(rates, steer + np.array([a, -a]))
            m = plant.step(np.zeros(4), h)
            f = m.nips.traction_along_n, m.nips.traction_across_n
            s, c = np.sin(m.p[6:8]), np.cos(m.p[6:8])
            fx = f[0] * s + f[1] * c
            rows.append((m.p[DELTA], m.pdot[DELTA], 0.5 * (fx[0] - fx[1])))
        return np.array(rows)

    base, excited = run(0.0), run(amplitude_rad)
    diff = excited - base
    t = np.arange(n) * h
    accel = np.gradient(diff[:, 1], t)
    keep = slice(5, n - 5)  # np.gradient's one-sided ends
    design = np.c_[accel[keep], diff[keep, 1], diff[keep, 0], np.ones(n - 10)]
    coef, *_ = np.linalg.lstsq(design, diff[keep, 2], rcond=None)
    residual = diff[keep, 2] - design @ coef
    sh = sc.sheet
    delta0 = float(base[0, 0])
    rigidity = bending_rigidity_n_m(sh.youngs_modulus_pa, sh.thickness_m, sh.poisson_ratio)
    r = ruck(delta0, rigidity, sh.grammage_g_m2 * 1e-3 * 9.81, sh.length_m)
    mass = ruck_mass_kg(r, sh.grammage_g_m2 * 1e-3, sh.length_m)
    damping = ruck_damping_n_s_m(r, rigidity, sh.length_m, sh.hinge_damping_s)
    slope = -2.0 / 7.0 * CreepLaw.from_scenario(sc).push_n(delta0) / delta0
    return RuckImpedance(
        delta_m=delta0,
        mass_kg=float(coef[0]),
        damping_n_s_m=float(coef[1]),
        stiffness_n_m=float(coef[2]),
        mass_factor=float(coef[0]) / mass,
        damping_factor=float(coef[1]) / damping if damping > 0.0 else math.nan,
        stiffness_factor=float(coef[2]) / slope,
        fit=float(1.0 - residual.var() / diff[keep, 2].var()),
    )
