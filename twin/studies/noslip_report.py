"""The no-slip study's report: report.md (tables, verdicts, thresholds) and its figures,
written from the study's rows (`twin.studies.noslip`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.studies.noslip_cases import (
    DIVERGENCE_TOL_M,
    DIVERGENCE_TOL_RAD,
    TARGET_DELTA_M,
    TARGET_PHI_RAD,
    TARGET_X_M,
)


# ---------------------------------------------------------------------------- report
def _fmt(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:.{digits}g}"


def _yes(flag: Any) -> str:
    return "yes" if flag else "no"


def _threshold(closed: list[dict[str, Any]], mu_n: float,
               start: str = "unsteered") -> tuple[float | None, float | None]:  # fmt: skip
    """(largest K that fails, smallest K that meets the targets) for one mu N and start."""
    pts = sorted(
        (r["k_n"], r["meets_targets"])
        for r in closed
        if r["creep"] == "physical" and r["mu_n"] == mu_n and r.get("start", "unsteered") == start
    )
    fails = [k for k, ok in pts if not ok]
    meets = [k for k, ok in pts if ok and (not fails or k > max(fails))]
    return (max(fails) if fails else None, min(meets) if meets else None)


def _k_order(row: dict[str, Any]) -> float:
    return math.inf if row["k_n"] is None else float(row["k_n"])


def _k_label(row: dict[str, Any]) -> str:
    return "typical" if row["k_n"] is None else f"{row['k_n']:g}"


def _controllers_figure(compared: list[dict[str, Any]], out_dir: Path, plt: Any) -> None:
    """|x|, |phi|, |delta| errors at 0.4 s against K, one line per controller."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.0))
    panels = (("x_m", 1e6, TARGET_X_M, "|x - x_d| [um]"),
              ("phi_rad", 1e3, TARGET_PHI_RAD, "|phi - phi_d| [mrad]"),
              ("delta_m", 1e6, TARGET_DELTA_M, "|delta - delta_d| [um]"))  # fmt: skip
    for i, name in enumerate(sorted({r["controller"] for r in compared})):
        runs = sorted(
            (r for r in compared if r["controller"] == name and r["k_n"] is not None),
            key=_k_order,
        )
        k = np.array([r["k_n"] for r in runs])
        for ax, (key, scale, _, _) in zip(axes, panels, strict=True):
            err = np.array([abs(r["final_error"][key]) * scale for r in runs])
            ax.loglog(k, np.maximum(err, 1e-4), "o-", color=f"C{i}", label=name)
            missed = np.array([not r["meets_targets"] for r in runs], dtype=bool)
            ax.loglog(k[missed], np.maximum(err[missed], 1e-4), "x", color="C3", ms=10)
    for ax, (_, scale, target, label) in zip(axes, panels, strict=True):
        ax.axhline(target * scale, color="k", ls=":", lw=0.8, label="target")
        ax.set_xlabel("creep coefficient K per nip [N]")
        ax.set_ylabel(label + " at 0.4 s (floor 1e-4)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(
        "The paper's controller and the creep-robust one on creeping nips (x: targets missed)"
    )
    fig.tight_layout()
    fig.savefig(out_dir / "controllers_vs_k.png", dpi=110)
    plt.close(fig)


def write_report(rows: list[dict[str, Any]], out_dir: Path, quick: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("error") is None]
    traction = [r for r in ok if r["family"] == "traction"]
    closed = [r for r in ok if r["family"] == "closed loop"]
    opened = [r for r in ok if r["family"] == "open loop"]
    compared = [r for r in ok if r["family"] == "controllers"]
    lines = [
        "# The no-slip study",
        "",
        f"{len(rows)} cases{' (quick)' if quick else ''}, {len(rows) - len(ok)} failed. Each "
        "nip follows the stated creep law F = K x creepage up to mu N (`contact.creep = "
        '"physical"`); a rubber-covered roller of these sizes has K = 20-200 N (the typical '
        "roller: 47 N along, 36 N across at 2 N). Every run case ran at h = 1e-4 s and "
        "5e-5 s; the twin's integrator is first order, so divergences are extrapolated to "
        "h -> 0 (2 D(h/2) - D(h)) and a case is *converged* when the h/2 run already gives "
        "the same verdict. The no-slip assumption *holds* when x, y, "
        f"delta stay within {DIVERGENCE_TOL_M * 1e6:g} um and phi within "
        f"{DIVERGENCE_TOL_RAD * 1e3:g} mrad of the paper's no-slip kinematics driven by the "
        "twin's own wheels over the whole pass.",
        "",
    ]
    failed = [r for r in rows if r.get("error")]
    for r in failed:
        lines.append(f"- {r['name']}: failed: {r['error']}")
    verdict = []
    for n in sorted({r["mu_n"] for r in closed}):
        worst, best = _threshold(closed, n)
        verdict.append(
            f"- **mu N = {n:g} N**: the paper's controller meets its targets only from "
            f"K = {_fmt(best)} N (fails up to {_fmt(worst)} N); on MuJoCo's own friction: "
            + _yes(
                next(
                    (
                        r["meets_targets"]
                        for r in closed
                        if r["creep"] == "solver" and r["mu_n"] == n
                    ),
                    None,
                )
            )
        )
    toed = sorted({r["mu_n"] for r in closed if r.get("start") == "rolling-equilibrium"})
    for n in toed:
        worst, best = _threshold(closed, n, "rolling-equilibrium")
        verdict.append(
            f"- **mu N = {n:g} N, wheels toed in at t = 0** (`contact.start = "
            f'"rolling-equilibrium"`): meets its targets from K = {_fmt(best)} N (fails up '
            f"to {_fmt(worst)} N)"
        )
    for name in sorted({r["controller"] for r in compared}):
        runs = sorted((r for r in compared if r["controller"] == name), key=_k_order)
        met = [_k_label(r) for r in runs if r["meets_targets"]]
        missed = [_k_label(r) for r in runs if not r["meets_targets"]]
        verdict.append(
            f"- **controller {name!r}** (from the rolling equilibrium, mu N = 2 N): meets the "
            f"targets at K = {', '.join(met) or 'none'}; misses them at "
            f"K = {', '.join(missed) or 'none'}"
        )
    lines += ["## The verdict", "", *verdict, ""]
    if traction:
        lines += [
            "## Traction curves (the rig)",
            "",
            "| case | K [N] | max deviation from the law (sticking) | K equivalent "
            "[N] | slides at a load of [N] |",
            "|---|---|---|---|---|",
        ]
        for r in traction:
            slide = next((p["load_n"] for p in r["points"] if p["sliding"]), None)
            lines.append(
                f"| {r['name']} | {_fmt(r['creep_coefficient_n'])} | "
                f"{_fmt(r['law_error_max'], 100)} % | {_fmt(r['equivalent_k_n'])} | "
                f"{_fmt(slide)} |"
            )
        lines += ["", "![traction curves](traction_curves.png)", ""]
    if closed:
        lines += [
            "## The paper's scenario, closed loop",
            "",
            "| case | K [N] | mu N [N] | x - x_d [um] | delta - delta_d [um] | sliding "
            "| traction at t=0 / mu N | max divergence (h -> 0) x / delta [um] | targets | holds "
            "| converged |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(closed, key=lambda r: (r["mu_n"], r["k_n"] or math.inf)):
            e, d = r["final_error"], r["divergence_h0"]
            lines.append(
                f"| {r['name']} | {_fmt(r['k_n'])} | {r['mu_n']:g} | {_fmt(e['x_m'], 1e6)} | "
                f"{_fmt(e['delta_m'], 1e6)} | {r['sliding_fraction']:.1%} | "
                f"{_fmt(r['traction_at_start'])} | {_fmt(d['x_m'], 1e6)} / "
                f"{_fmt(d['delta_m'], 1e6)} | {_yes(r['meets_targets'])} | {_yes(r['holds'])} "
                f"| {_yes(r['converged'])} |"
            )
        lines += [
            "",
            "![divergence against K](divergence_vs_k.png)",
            "",
            "![hold/fail map](hold_map.png)",
            "",
        ]
    if compared:
        lines += [
            "## Controllers on creeping nips",
            "",
            "The paper scenario from the rolling equilibrium (wheels toed in at t = 0), "
            "mu N = 2 N, K the same along and across (typical: the typical roller's 47 / 36 N). "
            "Targets at 0.4 s: |x - x_d| <= 20 um, |phi - phi_d| <= 0.1 mrad, "
            "|delta - delta_d| <= 1 um, never stretched.",
            "",
            "| controller | K [N] | x - x_d [um] | phi - phi_d [mrad] | delta - delta_d [um] "
            "| min delta [um] | sliding | targets | converged |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(compared, key=lambda r: (r["controller"], _k_order(r))):
            e = r["final_error"]
            lines.append(
                f"| {r['controller']} | {_k_label(r)} | {_fmt(e['x_m'], 1e6)} | "
                f"{_fmt(e['phi_rad'], 1e3)} | {_fmt(e['delta_m'], 1e6)} | "
                f"{_fmt(r['buckle_min_m'], 1e6)} | {r['sliding_fraction']:.1%} | "
                f"{_yes(r['meets_targets'])} | {_yes(r['converged'])} |"
            )
        lines += ["", "![the controllers against K](controllers_vs_k.png)", ""]
    if opened:
        lines += [
            "## Open loop (80 ms, square and centred, 0.5 N platen drag)",
            "",
            "| case | K [N] | max creepage | sliding | max divergence (h -> 0) x / y / delta [um]"
            " | phi [mrad] | holds | converged |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in opened:
            d = r["divergence_h0"]
            lines.append(
                f"| {r['name']} | {_fmt(r['k_n'])} | {_fmt(r['creepage_max'])} | "
                f"{r['sliding_fraction']:.1%} | {_fmt(d['x_m'], 1e6)} / {_fmt(d['y_m'], 1e6)} / "
                f"{_fmt(d['delta_m'], 1e6)} | {_fmt(d['phi_rad'], 1e3)} | {_yes(r['holds'])} | "
                f"{_yes(r['converged'])} |"
            )
    _figures(traction, closed, out_dir, plt)
    if compared:
        _controllers_figure(compared, out_dir, plt)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _figures(
    traction: list[dict[str, Any]], closed: list[dict[str, Any]], out_dir: Path, plt: Any
) -> None:
    if traction:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for i, r in enumerate(traction):
            stick = [p for p in r["points"] if not p["sliding"] and p["creepage"] is not None]
            slid = [p for p in r["points"] if p["sliding"] and p["creepage"] is not None]
            xi = np.array([p["creepage"] for p in stick])
            f = np.array([p["force_n"] for p in stick])
            ax.semilogx(np.maximum(xi, 1e-7) * 100, f, "o-", ms=4, color=f"C{i}", label=r["name"])
            # Past the cone a sliding nip hops (soft cone): drawn at the cone, not its force.
            for p in slid:
                ax.semilogx(max(p["creepage"], 1e-7) * 100, r["mu_n"], "x", ms=8, color=f"C{i}")
        mu_n = traction[0]["mu_n"]
        ax.axhline(mu_n, color="k", ls=":", lw=0.8, label="the cone mu N (x: sliding)")
        ax.set_xlabel("creepage [%]")
        ax.set_ylabel("tangential force per nip [N]")
        ax.set_title("Traction curves: the creep law against MuJoCo's own friction", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / "traction_curves.png", dpi=110)
        plt.close(fig)

    physical = [r for r in closed if r["creep"] == "physical"]
    if not physical:
        return
    groups = sorted({(r["mu_n"], r.get("start", "unsteered")) for r in physical})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for n, start in groups:
        members = [r for r in physical if (r["mu_n"], r.get("start", "unsteered")) == (n, start)]
        pts = sorted(
            (r["k_n"], abs(r["final_error"]["x_m"]), abs(r["final_error"]["delta_m"]))
            for r in members
        )
        k, ex, ed = (np.array(v) for v in zip(*pts, strict=True))
        label = f"mu N = {n:g} N" + (", toed in" if start != "unsteered" else "")
        style = "s--" if start != "unsteered" else "o-"
        axes[0].loglog(k, np.maximum(ex, 1e-8) * 1e6, style, label=label)
        axes[1].semilogx(k, ed * 1e6, style, label=label)
    axes[0].axhline(TARGET_X_M * 1e6, color="k", ls=":", lw=0.8, label="target 20 um")
    axes[1].axhline(TARGET_DELTA_M * 1e6, color="k", ls=":", lw=0.8, label="target 1 um")
    for ax in axes:
        ax.axvspan(20, 200, color="C2", alpha=0.12, label="rubber rollers")
        ax.set_xlabel("creep coefficient K per nip [N]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("|x - x_d| at 0.4 s [um]")
    axes[1].set_ylabel("|delta - delta_d| at 0.4 s [um]")
    fig.suptitle("The paper's controller on creeping nips: its errors at 0.4 s against K")
    fig.tight_layout()
    fig.savefig(out_dir / "divergence_vs_k.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    rows = list(groups)
    for r in physical:
        colour = "C2" if r["meets_targets"] else "C3"
        marker = "o" if r["converged"] else "x"
        ax.semilogx(r["k_n"], rows.index((r["mu_n"], r.get("start", "unsteered"))), marker,
                    color=colour, ms=9)  # fmt: skip
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"mu N {n:g} N" + (", toed in" if st != "unsteered" else "")
                        for n, st in rows], fontsize=8)  # fmt: skip
    ax.axvspan(20, 200, color="C2", alpha=0.12)
    ax.set_xlabel("creep coefficient K per nip [N] (shaded: rubber rollers)")
    ax.set_title("Paper's targets met (green) or missed (red); x: timesteps disagree", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out_dir / "hold_map.png", dpi=110)
    plt.close(fig)
