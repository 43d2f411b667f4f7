"""The no-slip study's report: report.md (tables, verdicts) and its figures, written from the
study's rows (`twin.experiments.studies.noslip`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.experiments.studies.noslip_cases import (
    DISCRETISATIONS,
    DIVERGENCE_TOL_M,
    DIVERGENCE_TOL_RAD,
)


def _fmt(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:.{digits}g}"


def _yes(flag: Any) -> str:
    return "yes" if flag else "no"


def _verdict(run: dict[str, Any]) -> str:
    """pass, or the requirements it failed, shortened."""
    if run["passed"]:
        return "pass"
    short = {"registers laterally": "x", "registers in skew": "phi", "holds the buckle": "delta",
             "never stretched": "stretched", "the buckle has settled": "settled",
             "the nips do not slide": "slides"}  # fmt: skip
    return "FAIL " + "/".join(short.get(name, name) for name in run["failed"])


def _controllers_section(rows: list[dict[str, Any]]) -> list[str]:
    controllers = sorted({r["controller"] for r in rows})
    rollers = list(dict.fromkeys(r["roller"] for r in rows))
    by = {(r["roller"], r["controller"]): r for r in rows}
    head = "| roller | K along / across [N] | mu N [N] |"
    rule = "|---|---|---|"
    for c in controllers:
        head += f" {c}: twin | late p2p delta [um] | converged | analytic |"
        rule += "---|---|---|---|"
    lines = [
        "## Controllers over the acceptance matrix",
        "",
        "The paper scenario from the rolling equilibrium; each verdict is the scenario's six "
        "requirements (x 20 um, phi 0.1 mrad, delta 1 um at the end; never stretched; the "
        "last quarter's delta within 0.25 um peak to peak; nips sliding at most 1 % of the "
        "run), on the twin at (n, h) and again at (2n, h) and (n, h/2): *converged* when the "
        "three agree. *analytic*: the analytic creep plant's verdict on the same case. "
        "FAIL lists the requirements missed (x, phi, delta, stretched, settled, slides).",
        "",
        head,
        rule,
    ]
    for roller in rollers:
        first = next(by[(roller, c)] for c in controllers if (roller, c) in by)
        k = (f"{_fmt(first.get('k_along_n'))} / {_fmt(first.get('k_across_n'))}"
             if first["creep"] == "physical" else "MuJoCo's own")  # fmt: skip
        line = f"| {roller} | {k} | {_fmt(first.get('mu_n'))} |"
        for c in controllers:
            r = by.get((roller, c))
            if r is None or r.get("error"):
                line += f" {'error: ' + r['error'][:40] if r else 'n/a'} | | | |"
                continue
            predicted = "n/a" if r["predicted"] is None else _verdict(r["predicted"])
            line += (f" {_verdict(r)} | {_fmt(r['late_peak_to_peak_delta_m'], 1e6)} | "
                     f"{_yes(r['converged'])} | {predicted} |")  # fmt: skip
        lines.append(line)
    lines += ["", "![the acceptance matrix](controllers_matrix.png)", "",
              "![convergence](convergence.png)", ""]  # fmt: skip
    return lines


def _summary_lines(closed: list[dict[str, Any]]) -> list[str]:
    out = []
    for c in sorted({r["controller"] for r in closed}):
        rs = [r for r in closed if r["controller"] == c and not r.get("error")]
        for family in ("controllers", "media"):
            fam = [r for r in rs if r["family"] == family]
            if not fam:
                continue
            passed = [r["roller"] or r["name"] for r in fam if r["passed"]]
            missed = [r["roller"] or r["name"] for r in fam if not r["passed"]]
            unconverged = [r["roller"] or r["name"] for r in fam if not r["converged"]]
            predicted = [r for r in fam if r["predicted"] is not None]
            agree = sum(r["predicted"]["passed"] == r["passed"] for r in predicted)
            out.append(
                f"- **{c}**, {family}: meets every requirement in {len(passed)} of {len(fam)} "
                f"cases (misses: {', '.join(missed) or 'none'}); unconverged: "
                f"{', '.join(unconverged) or 'none'}; the analytic creep plant gives the twin's "
                f"verdict in {agree} of {len(predicted)}"
            )
    return out


def _media_section(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "## Media (the printer scenario over grammage)",
        "",
        "Thickness in proportion to grammage (0.1 mm at 80 g/m^2), the same modulus; each "
        "medium at the buckle contact theory chooses (`operating_point`: the ruck's push at "
        "most 40 % of mu N, its negative stiffness at most half the patch's) at the lowest nip "
        "force that makes it feasible (its ruck at most 90 % of the span). *push at 5 um*: "
        "what the ruck alone pushes at the paper's buckle, against the cone.",
        "",
        "| grammage [g/m^2] | nip force [N] | buckle [um] | set by | push / mu N | ruck "
        "length [mm] | push at 5 um / mu N | strips | paper | creep-robust |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    media = list(dict.fromkeys(r["medium"]["grammage_g_m2"] for r in rows))
    for g in media:
        members = [r for r in rows if r["medium"]["grammage_g_m2"] == g]
        m = members[0]["medium"]
        verdicts = {r["controller"]: r for r in members}
        if not m["feasible"]:
            cells = f"refused: {m['infeasible_because']} | |"
        else:
            cells = " | ".join(
                _verdict(verdicts[c]) + ("" if verdicts[c]["converged"] else " (unconverged)")
                + f", analytic {_verdict(verdicts[c]['predicted'])}"
                if c in verdicts and not verdicts[c].get("error") else "n/a"
                for c in ("paper", "creep-robust")
            ) + " |"  # fmt: skip
        lines.append(
            f"| {g:g} | {m['nip_force_n']:g} | {_fmt(m['buckle_m'], 1e6)} | {m['limited_by']} | "
            f"{m['push_fraction']:.0%} | {_fmt(m['ruck_length_m'], 1e3)} | "
            f"{m['paper_buckle_push_fraction']:.0%} | {m['n_strips']} | {cells}"
        )
    lines += ["", "![media](media.png)", ""]
    return lines


def write_report(rows: list[dict[str, Any]], out_dir: Path, quick: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("error") is None]
    traction = [r for r in ok if r["family"] == "traction" and r["manoeuvre"].startswith("trac")]
    steps = [r for r in ok if r["family"] == "traction" and r["manoeuvre"].startswith("step")]
    closed = [r for r in ok if r["manoeuvre"] == "closed-loop"]
    matrix = [r for r in rows if r["family"] == "controllers"]
    media = [r for r in rows if r["family"] == "media" and r.get("error") is None]
    opened = [r for r in ok if r["family"] == "open loop"]
    lines = [
        "# The no-slip study",
        "",
        f"{len(rows)} cases{' (quick)' if quick else ''}, {len(rows) - len(ok)} failed to run. "
        "Each nip follows the first-order law of rolling contact, (sigma / V) dF/dt + F = "
        'K x creepage, up to the cone mu N (`contact.creep = "physical"`); a rubber-covered '
        "roller of these sizes has K = 20-200 N (the typical roller: 47 N along, 36 N across "
        "at 2 N; sigma 3.2 / 2.5 mm).",
        "",
    ]
    lines += [f"- {r['name']}: failed to run: {r['error']}" for r in rows if r.get("error")]
    lines += ["## The verdict", "", *_summary_lines(closed), ""]
    if traction:
        lines += [
            "## Traction curves (the rig)",
            "",
            "| case | K [N] | max deviation from the law (sticking) | K equivalent [N] | "
            "slides at a load of [N] |",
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
    if steps:
        lines += [
            "## The law's dynamics (a step in creepage on a rolling nip)",
            "",
            "| case | K [N] | V [m/s] | sigma [mm] | sigma / V [ms] | solver's own lag [ms] | "
            "response time [ms] | off sigma / V + lag |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in steps:
            lines.append(
                f"| {r['name']} | {_fmt(r['creep_coefficient_n'])} | {r['speed_m_s']:g} | "
                f"{_fmt(r['relaxation_length_m'], 1e3)} | "
                f"{_fmt(r['expected_response_time_s'], 1e3)} | {_fmt(r['solver_lag_s'], 1e3)} | "
                f"{_fmt(r['response_time_s'], 1e3)} | {r['response_error']:+.1%} |"
            )
        lines += ["", "![step responses](step_responses.png)", ""]
    if matrix:
        lines += _controllers_section(matrix)
    if media:
        lines += _media_section(media)
    if opened:
        lines += [
            "## Open loop (80 ms, square and centred, 0.5 N platen drag, unsteered start)",
            "",
            "The no-slip assumption *holds* when x, y, delta stay within "
            f"{DIVERGENCE_TOL_M * 1e6:g} um and phi within {DIVERGENCE_TOL_RAD * 1e3:g} mrad of "
            "the no-slip kinematics driven by the twin's own wheels, extrapolated to h -> 0 "
            "(2 D(h/2) - D(h)); *converged* when h/2 gives the same verdict.",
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
    _traction_figures(traction, steps, out_dir, plt)
    if matrix:
        _matrix_figure([r for r in matrix if not r.get("error")], out_dir, plt)
        _convergence_figure(closed, out_dir, plt)
    if media:
        _media_figure(media, out_dir, plt)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _traction_figures(
    traction: list[dict[str, Any]], steps: list[dict[str, Any]], out_dir: Path, plt: Any
) -> None:
    if traction:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for i, r in enumerate(traction):
            stick = [p for p in r["points"] if not p["sliding"] and p["creepage"] is not None]
            slid = [p for p in r["points"] if p["sliding"] and p["creepage"] is not None]
            xi = np.array([p["creepage"] for p in stick])
            f = np.array([p["force_n"] for p in stick])
            ax.semilogx(np.maximum(xi, 1e-7) * 100, f, "o-", ms=4, color=f"C{i}", label=r["name"])
            for p in slid:  # past the cone: drawn at the cone
                ax.semilogx(max(p["creepage"], 1e-7) * 100, r["mu_n"], "x", ms=8, color=f"C{i}")
        ax.axhline(traction[0]["mu_n"], color="k", ls=":", lw=0.8, label="the cone mu N")
        ax.set_xlabel("creepage [%]")
        ax.set_ylabel("tangential force per nip [N]")
        ax.set_title("Traction curves: the creep law against MuJoCo's own friction", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / "traction_curves.png", dpi=110)
        plt.close(fig)
    if steps:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for i, r in enumerate(steps):
            t = np.array(r["time_s"])
            f = np.array(r["force_n"])
            t0 = t[np.argmax(np.abs(f - f[0]) > 1e-9)] if np.any(np.abs(f - f[0]) > 1e-9) else 0
            tau = r["expected_response_time_s"]
            span = f[-1] - f[0]
            ax.plot((t - t0) / tau, (f - f[0]) / span if span else f, color=f"C{i}", lw=1,
                    label=r["name"])  # fmt: skip
        s = np.linspace(0.0, 5.0, 200)
        ax.plot(s, 1.0 - np.exp(-s), "k--", lw=1, label="1 - exp(-t V / sigma)")
        ax.set_xlim(-0.5, 5.0)
        ax.set_xlabel("time since the step / (sigma / V)")
        ax.set_ylabel("traction change / its steady value")
        ax.set_title(
            "The law's response to a creepage step: sigma / V, not the solver's", fontsize=9
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out_dir / "step_responses.png", dpi=110)
        plt.close(fig)


def _matrix_figure(rows: list[dict[str, Any]], out_dir: Path, plt: Any) -> None:
    """Per roller and controller: the twin's late delta peak to peak (o pass, x fail; hollow:
    unconverged) with the analytic prediction beside it (squares)."""
    controllers = sorted({r["controller"] for r in rows})
    rollers = list(dict.fromkeys(r["roller"] for r in rows))
    fig, ax = plt.subplots(figsize=(8.0, 0.28 * len(rollers) + 1.8))
    for j, c in enumerate(controllers):
        for i, roller in enumerate(rollers):
            r = next((x for x in rows if x["roller"] == roller and x["controller"] == c), None)
            if r is None:
                continue
            y = i + (j - 0.5 * (len(controllers) - 1)) * 0.3
            marks = [(r["late_peak_to_peak_delta_m"], "o" if r["passed"] else "X", 0.0)]
            if r["predicted"] is not None:
                p = r["predicted"]
                marks.append((p["late_peak_to_peak_delta_m"], "s" if p["passed"] else "P", 0.1))
            for value, marker, offset in marks:
                face = f"C{j}" if (marker in "sP" or r["converged"]) else "none"
                ax.semilogx(max(value, 1e-10) * 1e6, y + offset, marker, ms=7, color=f"C{j}",
                            mfc=face, alpha=0.55 if marker in "sP" else 1.0)  # fmt: skip
        ax.plot([], [], "o", color=f"C{j}", label=f"{c} (twin; X: fails)")
        ax.plot([], [], "s", color=f"C{j}", alpha=0.55, label=f"{c} (analytic; P: fails)")
    ax.axvline(0.25, color="k", ls=":", lw=0.8, label="0.25 um (settled)")
    ax.set_yticks(range(len(rollers)))
    ax.set_yticklabels(rollers, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("late delta peak to peak [um] (floor 1e-4; hollow: unconverged)")
    ax.set_title("Controllers over the acceptance matrix: twin and analytic prediction", fontsize=9)
    ax.grid(alpha=0.3, which="both", axis="x")
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(out_dir / "controllers_matrix.png", dpi=110)
    plt.close(fig)


def _convergence_figure(rows: list[dict[str, Any]], out_dir: Path, plt: Any) -> None:
    """Each closed-loop case's |x error| and late delta peak to peak at its discretisations."""
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.2))
    markers = {"n,h": "o", "2n,h": "^", "n,h/2": "v"}
    names = [r["name"] for r in rows]
    for i, r in enumerate(rows):
        for disc in DISCRETISATIONS:
            run = r["runs"].get(disc)
            if run is None:
                continue
            colour = "C2" if run["passed"] else "C3"
            axes[0].semilogy(i, max(abs(run["final_error"]["x_m"]), 1e-9) * 1e6, markers[disc],
                             color=colour, mfc="none" if disc != "n,h" else colour)  # fmt: skip
            axes[1].semilogy(i, max(run["late_peak_to_peak_delta_m"], 1e-10) * 1e6,
                             markers[disc], color=colour,
                             mfc="none" if disc != "n,h" else colour)  # fmt: skip
        if not r["converged"]:
            for ax in axes:
                ax.axvspan(i - 0.4, i + 0.4, color="C1", alpha=0.15)
    for disc, m in markers.items():
        axes[0].plot([], [], m, color="k", mfc="none" if disc != "n,h" else "k", label=disc)
    axes[0].axhline(20.0, color="k", ls=":", lw=0.8)
    axes[1].axhline(0.25, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("|x - x_d| at the end [um]")
    axes[1].set_ylabel("late delta peak to peak [um]")
    for ax in axes:
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=90, fontsize=5)
        ax.grid(alpha=0.3, which="both", axis="y")
    axes[0].legend(fontsize=7)
    fig.suptitle("Convergence: green pass, red fail at (n, h), (2n, h), (n, h/2); shaded: the "
                 "verdicts differ", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(out_dir / "convergence.png", dpi=110)
    plt.close(fig)


def _media_figure(rows: list[dict[str, Any]], out_dir: Path, plt: Any) -> None:
    """Per grammage: the operating point's buckle and the push at 5 um against the cone; the
    controllers' verdicts as markers."""
    media: dict[float, list[dict[str, Any]]] = {}
    for r in rows:
        media.setdefault(r["medium"]["grammage_g_m2"], []).append(r)
    g = np.array(sorted(media))
    first = [media[x][0]["medium"] for x in g]
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0))
    axes[0].semilogy(g, [m["buckle_m"] * 1e6 for m in first], "k.-", label="operating point")
    for j, c in enumerate(("paper", "creep-robust")):
        for x in g:
            found = [m for m in media[x] if m["controller"] == c]
            m = media[x][0]["medium"]
            if not found:
                axes[0].semilogy(x, m["buckle_m"] * 1e6, "k*", ms=10)
                continue
            passed = found[0]["passed"]
            axes[0].semilogy(x + (j - 0.5) * 4, m["buckle_m"] * 1e6, "o" if passed else "X",
                             color=f"C{j}", ms=8)  # fmt: skip
        axes[0].plot([], [], "o", color=f"C{j}", label=f"{c} (X: fails)")
    axes[0].plot([], [], "k*", label="refused: the ruck does not fit")
    axes[0].set_ylabel("buckle at the operating point [um]")
    axes[1].plot(g, [m["paper_buckle_push_fraction"] * 100 for m in first], "o-",
                 label="ruck push at the paper's 5 um")  # fmt: skip
    axes[1].plot(g, [m["push_fraction"] * 100 for m in first], "s-",
                 label="ruck push at the operating point")  # fmt: skip
    axes[1].axhline(100, color="C3", ls=":", label="the cone")
    axes[1].set_ylabel("push / mu N [%] (at the medium's nip force)")
    for ax in axes:
        ax.set_xlabel("grammage [g/m^2]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Media on the printer: where each is held, and where the ruck alone is too much",
                 fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(out_dir / "media.png", dpi=110)
    plt.close(fig)
