"""The traction-curve rig: what a lab measures on a real roller, run on the twin's nips.

The scenario's sheet is fed straight (unsteered, both wheels at the scenario's speed, the
sheet flat: no buckle) while a steady tangential load is applied to it, opposite to the
wheels' heading (`along`, a drag) or across it (`across`, a side load), in steps from small to
past the Coulomb cone (the rig stops at the first step that slides: past the cone the sheet
runs away from the nips). Each nip then carries half the load. Per step, once steady: each nip's
tangential force and creepage (slip speed at the contact point over the rolling speed
r |th_dot|, along or across the heading, signed so that force = K x creepage) and whether it
slides. Samples in which a wheel crosses a strip hinge (it then touches two strips, and the
sheet's discretisation, not the contact, sets its creep for a few ms) are left out and counted.
The load's resultant acts at the middle of the nip line, so that it turns nothing (a side load
at the sheet's centre of mass, 0.16 m behind the nips here, would also load the nips along
the heading, against each other). The points lie on the stated law K x creepage up to mu N
(`twin.nips`), or, with
`contact.creep = "solver"`, on MuJoCo's own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import Scenario, parse_scenario, with_overrides
from twin.errors import ConfigError, SimulationError
from twin.schema import json_text

DIRECTIONS = ("along", "across")
#: Load per nip as a fraction of mu N: the linear range, the cone, and past it.
LOAD_FRACTIONS = (0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9, 1.05, 1.2)
#: Each load step lasts this long; its second half is averaged (the creep's build-up time is
#: V / (K R) <= 3 ms here, the sheet's response faster still).
STEP_S = 0.02
#: After a wheel has crossed a strip hinge its creep takes ~3 build-up times to settle again.
HINGE_RELAX_S = 0.02
#: A step interrupted by hinge crossings runs at most this many times its length.
MAX_STEP_FACTOR = 4


@dataclass(frozen=True)
class TractionPoint:
    force_n: float  # mean tangential force per nip on the sheet, in the load's reaction direction
    creepage: float  # mean creepage of the nips, signed like force_n
    sliding: bool  # the nips were on the cone for most of the step's second half
    load_n: float  # the load per nip applied
    normal_n: float  # mean normal force per nip
    hinge_samples: int  # samples left out: a wheel on a strip hinge (two contacts)


def rig_scenario(scenario: Scenario) -> Scenario:
    """The scenario fed straight, square and flat (no buckle, no drag), for the rig."""
    text = with_overrides(
        scenario.source_text,
        {"initial.x_m": 0.0, "initial.phi_deg": 0.0, "sheet.initial_buckle_m": 0.0,
         "contact.platen_drag_n": 0.0},
    )  # fmt: skip
    return parse_scenario(text, origin=f"traction rig of {scenario.name!r}")


def traction_curve(
    scenario: Scenario, direction: str, fractions: tuple[float, ...] = LOAD_FRACTIONS
) -> list[TractionPoint]:
    """Run the rig; one point per load fraction of mu N."""
    from twin.plant_mujoco import MujocoPlant

    if direction not in DIRECTIONS:
        raise ConfigError(f"direction must be one of {list(DIRECTIONS)}, got {direction!r}")
    rig = rig_scenario(scenario)
    plant = MujocoPlant(rig)
    r, mu_n = rig.mechanism.wheel_radius_m, rig.contact.cone_n
    w = rig.initial.speed_m_s / r
    plant.hold(np.array([w, w]), np.zeros(2))
    period = rig.simulation.control_period_s
    steps = round(STEP_S / period)
    points = []
    for fraction in fractions:
        load = fraction * mu_n
        # Both nips resist: the sheet carries 2 x load, against the heading or across it.
        force = (0.0, -2.0 * load) if direction == "along" else (-2.0 * load, 0.0)
        forces, creep, sliding, normal = [], [], [], []
        skipped = 0
        hinge_at = -np.inf  # when a wheel last touched two strips
        for i in range(MAX_STEP_FACTOR * steps):
            plant.sheet.apply_load(np.array(force))
            try:
                m = plant.step(np.zeros(4), period)
            except SimulationError:  # sliding past the cone, the sheet has left the nips
                sliding.append(np.array([True, True]))
                break
            # A wheel crossing a strip hinge touches two strips: its creep is the hinge's, not
            # the contact's, until it has relaxed again; those samples are left out (counted)
            # and the step runs on until it has its samples.
            counts = plant.nips.contact_counts()
            if (counts > 1).any():
                hinge_at = m.time_s
            if i < steps // 2 or m.time_s - hinge_at < HINGE_RELAX_S:
                skipped += i >= steps // 2
                continue
            if (counts == 0).any():  # a sliding nip hops off the sheet: it holds nothing
                sliding.append(np.array([True, True]))
                if len(sliding) >= steps - steps // 2:
                    break
                continue
            speed = r * np.abs(m.pdot[4:6])
            if direction == "along":
                forces.append(m.nips.traction_along_n)
                creep.append(-m.nips.slip_along_m_s / speed)
            else:
                forces.append(m.nips.traction_across_n)
                creep.append(-m.nips.slip_across_m_s / speed)
            sliding.append(m.nips.sliding)
            normal.append(m.nips.normal_force_n)
            if len(sliding) >= steps - steps // 2:
                break
        if not forces:  # the nips let go (or the sheet left them) before any steady sample
            forces, creep, normal = [np.full(2, np.nan)], [np.full(2, np.inf)], [np.zeros(2)]
        k = rig.contact.creep_coefficients_n()[DIRECTIONS.index(direction)]
        force_mean, creep_mean = float(np.mean(forces)), float(np.mean(creep))
        points.append(
            TractionPoint(
                force_n=force_mean,
                creepage=creep_mean,
                # On the cone for most of the step, or creeping far past the law: sliding.
                sliding=bool(
                    np.mean(sliding) > 0.5 or not abs(creep_mean) <= 2.0 * abs(force_mean) / k
                ),
                load_n=load,
                normal_n=float(np.mean(normal)),
                hinge_samples=skipped,
            )
        )
        if points[-1].sliding:  # past the cone the sheet runs away: one point shows it
            break
    return points


def write_traction(scenario: Scenario, direction: str, out_dir: Path) -> dict[str, Any]:
    """Run the rig and write traction.json and traction.png into out_dir."""
    points = traction_curve(scenario, direction)
    along, across = scenario.contact.creep_coefficients_n()
    k = along if direction == "along" else across
    result = {
        "scenario": scenario.name,
        "direction": direction,
        "creep": scenario.contact.creep.value,
        "creep_coefficient_n": k,
        "mu_n": scenario.contact.cone_n,
        "speed_m_s": scenario.initial.speed_m_s,
        "timestep_s": scenario.simulation.timestep_s,
        "points": [
            {
                "force_n": p.force_n,
                "creepage": p.creepage,
                "sliding": p.sliding,
                "load_n": p.load_n,
                "normal_n": p.normal_n,
            }
            for p in points
        ],
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    # A nip that let go has no force or creepage: null in the file.
    (out_dir / "traction.json").write_text(json_text(result) + "\n", encoding="utf-8")
    _figure(result, out_dir / "traction.png")
    return result


def _figure(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k, mu_n = result["creep_coefficient_n"], result["mu_n"]
    pts = [p for p in result["points"] if p["creepage"] is not None and p["force_n"] is not None]
    xi = np.array([p["creepage"] for p in pts])
    f = np.array([p["force_n"] for p in pts])
    slid = np.array([p["sliding"] for p in pts], dtype=bool)
    law_x = np.linspace(0.0, max(1.3 * mu_n / k, float(np.max(np.abs(xi), initial=0.0))), 200)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(law_x * 100, np.minimum(k * law_x, mu_n), "k-", lw=1,
            label=f"law: K x creepage, K = {k:.4g} N, up to mu N = {mu_n:.3g} N")  # fmt: skip
    ax.plot(xi[~slid] * 100, f[~slid], "o", label="twin: sticking")
    ax.plot(xi[slid] * 100, f[slid], "x", color="C3", label="twin: sliding")
    ax.set_xlabel(f"creepage {result['direction']} the heading [%]")
    ax.set_ylabel("tangential force per nip [N]")
    ax.set_title(
        f"Traction curve ({result['creep']} creep), V = {result['speed_m_s']:g} m/s, "
        f"h = {result['timestep_s']:g} s",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
