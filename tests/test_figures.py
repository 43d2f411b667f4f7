"""The figures read at a glance, checked on the figure objects: one quantity and one unit per
axis, the unit in the label with the SI prefix the data's magnitude needs, legends beside the
axes (never on the data), and the slip figure's nip states on strips of their own."""

from __future__ import annotations

import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.core.units import scaled, scaled_together, si
from twin.engine.loop import run_analytic, run_mujoco
from twin.outputs.figures import PAPER_FIGURES, draw_buckle, draw_fig8, draw_slip, series
from twin.records.trajectory import RunResult

UNIT = re.compile(r"\[([^\]]+)\]$")
#: Units an axis may carry: SI prefixes on m, rad, m/s, rad/s, N; deg for the paper's angles.
ALLOWED = re.compile(r"^[zafpnumk]?(m|rad|m/s|rad/s|N)$|^deg$")


@pytest.fixture(scope="module")
def analytic() -> RunResult:
    return run_analytic(load_scenario("paper"))


@pytest.fixture(scope="module")
def twin_run() -> RunResult:
    scenario: Scenario = load_scenario("paper")
    return run_mujoco(parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.06})))


def check_axes(fig: Figure) -> list[Axes]:
    """Every data axis: one unit, allowed, in its label; its legend (if any) beside it; its
    series' largest magnitude in [1, 1000) of the unit when the unit has a prefix."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    checked = []
    for ax in fig.axes:
        label = ax.get_ylabel()
        if not label:  # the slip figure's state strips: named rows, no unit
            continue
        units = re.findall(r"\[([^\]]+)\]", label)
        assert len(units) == 1 and UNIT.search(label), f"one unit per axis: {label!r}"
        assert ALLOWED.match(units[0]), f"unit {units[0]!r} of {label!r}"
        legend = ax.get_legend()
        if legend is not None:
            box, area = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
            assert box.x0 >= area.x1 - 1, f"the legend of {label!r} sits on the data"
        # The axis is scaled to its series together (not to a no-slip curve that is drawn
        # on it but may leave it).
        lines = [line for line in ax.get_lines() if len(line.get_ydata()) > 2
                 and "may leave" not in str(line.get_label())]  # fmt: skip
        peak = max((float(np.nanmax(np.abs(line.get_ydata()))) for line in lines), default=0.0)
        if units[0] not in ("deg", "m", "rad", "m/s", "rad/s", "N") and peak > 0:
            assert 1.0 <= peak < 1000.0 * (1 + 1e-9), f"{label!r} peaks at {peak}"
        checked.append(ax)
    assert ax.get_xlabel() == "time [s]" or any(a.get_xlabel() == "time [s]" for a in fig.axes)
    plt.close(fig)
    return checked


def test_the_si_prefix_follows_the_magnitude() -> None:
    assert scaled(np.array([0.0, -0.0208]), "m")[1] == "mm"  # 20.8 mm, not 2.08e4 um
    values, unit = scaled(np.array([3e-6, -5e-6]), "m")
    assert unit == "um" and np.allclose(values, [3.0, -5.0])
    assert scaled(np.array([4e-4]), "rad")[1] == "urad"
    assert scaled(np.array([0.5]), "m/s")[1] == "mm/s"
    assert scaled(np.array([2.0]), "N")[1] == "N"
    assert scaled(np.zeros(3), "m")[1] == "m"  # nothing to scale by
    assert scaled(np.array([30.0]), "deg")[1] == "deg"  # the paper's angles stay in degrees
    assert scaled(np.array([1e-20]), "m")[1] == "zm"
    (a, b), unit = scaled_together([np.array([1e-6]), np.array([2e-3])], "m")
    assert unit == "mm" and a[0] == pytest.approx(1e-3) and b[0] == pytest.approx(2.0)
    # The printed summary: 20.8 mm, not 2.076e+04 um.
    assert si(0.020757, "m") == "20.76 mm" and si(None, "m") == "n/a"
    assert si(-2.067e-8, "m") == "-20.67 nm" and si(5.969e-5, "rad") == "59.69 urad"


def test_a_long_series_is_drawn_as_its_envelope() -> None:
    fig, ax = plt.subplots()
    t = np.linspace(0.0, 1.0, 20_001)
    y = np.where(np.arange(t.size) % 2, 1.0, -1.0)  # chatter: every sample flips
    series(ax, t, y, "chatter")
    (line,) = ax.get_lines()
    assert len(line.get_xdata()) < 2000  # the bins' means, not 20,001 points
    assert ax.collections, "the band from min to max"
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == -1.0 and band.max() == 1.0
    plt.close(fig)


@pytest.mark.parametrize(("name", "draw"), PAPER_FIGURES)
def test_the_paper_figures_read_at_a_glance(analytic: RunResult, name: str, draw: object) -> None:
    axes = check_axes(draw(analytic.trajectory, "paper, analytic plant"))  # type: ignore[operator]
    assert axes


def test_the_fig8_legend_is_beside_the_buckle(analytic: RunResult) -> None:
    fig = draw_fig8(analytic.trajectory, "t")
    (ax,) = fig.axes
    assert ax.get_ylabel() == "buckle delta [um]"
    assert "stretched below this line" in [t.get_text() for t in ax.get_legend().get_texts()]
    check_axes(fig)


@pytest.mark.slow
def test_the_twin_figures_read_at_a_glance(twin_run: RunResult) -> None:
    assert twin_run.twin is not None
    slip = draw_slip(twin_run.trajectory, twin_run.twin, "t")
    strip = slip.axes[-1]
    assert [t.get_text() for t in strip.get_yticklabels()] == [
        "nip 1 slides", "nip 1 lost contact", "nip 2 slides", "nip 2 lost contact",
    ]  # fmt: skip
    labels = [ax.get_ylabel() for ax in slip.axes]
    assert labels[0].startswith("slip along heading [") and labels[2] == "normal force [N]"
    check_axes(slip)
    buckle = draw_buckle(twin_run.trajectory, twin_run.twin, "t")
    labels = [ax.get_ylabel() for ax in buckle.axes]
    # Lengths and the angle never share an axis (they did: um and urad on one).
    assert not any(("rad" in lab and re.search(r"\[[zafpnumk]?m\]", lab)) for lab in labels)
    assert sum("phi [" in lab for lab in labels) == 2
    check_axes(buckle)


def test_compare_draws_the_skew_apart_from_the_wheel_angles(tmp_path: object) -> None:
    """A 1 % change of one gain: phi differs by about a milliradian at most, which the
    wheels' rolling angles (tenths of a radian apart) hid on a shared axis."""
    from pathlib import Path

    import twin
    from twin.outputs.compare import draw_figure, load_run

    out = Path(str(tmp_path))
    twin.run("paper", out=out / "a", figures="none")
    twin.run("paper", out=out / "b", figures="none", overrides={"controller.k[2]": 60.6})
    fig = draw_figure(load_run(out / "a"), load_run(out / "b"))
    labels = [ax.get_ylabel() for ax in fig.axes]
    skew = next(ax for ax in fig.axes if ax.get_ylabel().startswith("sheet skew phi"))
    assert re.search(r"\[[zafpnum]rad\]$", skew.get_ylabel()), labels
    assert any(lab.startswith("rolling angles th1, th2") for lab in labels)
    check_axes(fig)


def test_the_sweep_figures_read_at_a_glance() -> None:
    """The envelope's legend beside the map, its boundaries named by the axis they were
    bisected along; the histograms count whole runs."""
    from twin.experiments.sweep import draw_envelope, draw_histograms, parse_spec

    spec = parse_spec(
        'name = "e"\nbase = "paper"\nplant = "analytic"\n'
        '[[vary]]\nkey = "initial.phi_deg"\ngrid = [-5.0, 5.0]\n'
        '[[vary]]\nkey = "initial.x_m"\ngrid = [-0.1, 0.0, 0.1]\n'
        '[[requirements]]\nname = "never stretched"\nmetric = "buckle.stretched"\nequals = false\n'
        '[refine]\nalong = "initial.x_m"\nacross = "initial.phi_deg"\ntolerance = 0.01\n'
    )
    grid = [(x, p) for x in (-0.1, 0.0, 0.1) for p in (-5.0, 5.0)]
    rows = [{"initial.x_m": x, "initial.phi_deg": p, "pass": abs(x) < 0.05,
             "peak_buckle_m": 5e-6 + 1e-7 * i, "settling_x_s": 0.19}
            for i, (x, p) in enumerate(grid)]  # fmt: skip
    boundary = [{"initial.x_m": 0.05, "initial.phi_deg": p, "from_pass": True} for p in (-5.0, 5.0)]
    fig = draw_envelope(spec, rows, boundary)
    fig.canvas.draw()
    (ax,) = fig.axes
    assert ax.get_xlabel() == "initial.x_m" and ax.get_ylabel() == "initial.phi_deg"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "boundary (pass at smaller initial.x_m)" in texts
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    assert ax.get_legend().get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x1 - 1
    plt.close(fig)
    fig = draw_histograms(rows)
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.get_ylabel() == "runs" and UNIT.search(ax.get_xlabel())
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks)
    plt.close(fig)
