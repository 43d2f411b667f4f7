"""The analytic closed loop, compiled: eq 17 driven by the paper's law, plus its DSC filter.

State ``X = [p (0:8), pdot (8:16), z (16:18)]`` (z: the DSC filter state, eq 24). The
right-hand side is composed of the model's and the controller's kernels, which numba compiles
into one function (`register_jitable`); the RK4 loop over it is compiled too, so a 0.4 s run
of 1600 steps costs about a millisecond instead of the ~60 ms of the same arithmetic
interpreted by CPython.

The plant's geometry and buckle convention (`plant`) are passed apart from the controller's
parameters (`PaperController.params`), so a controller built on one convention can drive a
plant with the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from controllers.creep_robust import N_OBSERVER, N_ROBUST, robust_start, robust_update
from controllers.interface import KernelSpec
from controllers.paper import (
    MIN_ROLLING_SPEED_M_S,
    PaperController,
    paper_law,
    sampled_law,
    singular_error,
)
from twin.config import Scenario
from twin.core.errors import ConfigError, SimulationError
from twin.core.integrate import check_step
from twin.core.kernel import use_source_keyed_cache
from twin.core.model import DELTA, PHI1, PHI2, TH1, TH2, NipModel, eq17_top

# Importing the analytic plant tells numba of every kernel defined so far (`twin.core.kernel`).
from twin.plants.analytic import (
    N_SLIP,
    AnalyticPlant,
    WholeRun,
    continuous_only_paper,
    flat_section,
    sampled_advance,
    sampled_rates,
)
from twin.records.table import SampleTable

use_source_keyed_cache()  # before the first @numba.njit(cache=True) below

FloatArray = NDArray[np.float64]
N_CLOSED_LOOP = 18
# The compiled functions below carry no annotations: numba infers their types from the call.

#: Status codes of the compiled functions.
OK, WHEEL1_SINGULAR, WHEEL2_SINGULAR, NON_FINITE, COLLAPSED = 0, 1, 2, 3, 4


@register_jitable
def closed_loop_derivative(plant, params, t, s, out):
    """Write dX/dt at (t, s) into out; return a status (OK, or which wheel stopped rolling).

    plant = (b, r, sigma) of the plant; params = `PaperController.params`; s: the 18 states
    (a list of floats from Python, an array in compiled code).
    """
    p, pdot = s[0:8], s[8:16]
    r_ctl = params[1]
    if not r_ctl * abs(pdot[TH1]) >= MIN_ROLLING_SPEED_M_S:  # also catches nan
        return WHEEL1_SINGULAR
    if not r_ctl * abs(pdot[TH2]) >= MIN_ROLLING_SPEED_M_S:
        return WHEEL2_SINGULAR
    if not 2.0 * plant[0] + p[DELTA] > 0.0:  # the paper between the nips has zero length
        return COLLAPSED
    c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
    c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
    law = paper_law(params, t, p, pdot, s[16], s[17], c1, s1, c2, s2, 0.0, 0.0, 0.0, 0.0)
    top = eq17_top(plant[0], plant[1], plant[2], p, pdot, law[0], law[1], c1, s1, c2, s2)
    for i in range(8):
        out[i] = pdot[i]
    for i in range(4):
        out[8 + i] = top[i]
        out[12 + i] = law[i]  # J eta_dot = u (eq 14)
    out[16] = law[10]  # the filter's rate (eq 24)
    out[17] = law[11]
    return OK


@numba.njit(cache=True)
def _derivative(plant, params, t, x):
    out = np.empty(N_CLOSED_LOOP)
    status = closed_loop_derivative(plant, params, t, x, out)
    return out, status


@numba.njit(cache=True)
def _crossed_zero(x, stage):
    """Which wheel's rolling speed changed sign between the step's start and a stage (0: none).

    N is singular at zero speed; RK4 would step across that infinity unnoticed.
    """
    for k in range(2):
        if x[8 + TH1 + k] * stage[8 + TH1 + k] <= 0.0:
            return WHEEL1_SINGULAR + k
    return OK


@numba.njit(cache=True)
def _rk4(plant, params, x0, n_steps, h):
    """Fixed-step RK4; returns (states (n_steps + 1, 18), status, steps done, t and X of the
    offending stage).

    On a non-OK status the states are valid up to the last completed step (rows
    0..steps done) and the offending stage is reported for the error message.
    """
    n = x0.shape[0]
    states = np.empty((n_steps + 1, n))
    states[0] = x0
    k = np.empty((4, n))
    stage = np.empty(n)
    x = x0.copy()
    offsets = (0.0, 0.5, 0.5, 1.0)  # c_i of the classical tableau; a_i,i-1 = c_i
    for i in range(n_steps):
        t = i * h
        for s in range(4):
            if s == 0:
                stage[:] = x
            else:
                for j in range(n):
                    stage[j] = x[j] + offsets[s] * h * k[s - 1, j]
                crossed = _crossed_zero(x, stage)
                if crossed != OK:
                    return states, crossed, i, t + offsets[s] * h, stage.copy()
            status = closed_loop_derivative(plant, params, t + offsets[s] * h, stage, k[s])
            if status != OK:
                return states, status, i, t + offsets[s] * h, stage.copy()
        finite = True
        for j in range(n):
            x[j] += h / 6.0 * (k[0, j] + 2.0 * (k[1, j] + k[2, j]) + k[3, j])
            finite = finite and math.isfinite(x[j])
        if not finite:
            return states, NON_FINITE, i, t + h, x.copy()
        crossed = _crossed_zero(states[i], x)
        if crossed != OK:
            return states, crossed, i, t + h, x.copy()
        states[i + 1] = x
    return states, OK, n_steps, n_steps * h, x.copy()


class ClosedLoop:
    """The paper's controller on the analytic plant `plant_model` (by default its own)."""

    def __init__(self, controller: PaperController, plant_model: NipModel | None = None) -> None:
        md = controller.model if plant_model is None else plant_model
        self.controller = controller
        # Arrays, not tuples: numba checks a tuple argument's type element by element at every
        # call from Python (~100 us for 20 floats), an array's in well under a microsecond.
        self.plant = np.array([md.nip_half_span_m, md.wheel_radius_m, md.sigma])
        self.params = np.array(controller.params)

    def rhs(self, t: float, x: FloatArray) -> FloatArray:
        """dX/dt (compiled), for other integrators (e.g. scipy's solve_ivp)."""
        out, status = _derivative(self.plant, self.params, t, x)
        if status != OK:
            raise _error(status, float(t), np.asarray(x, dtype=float))
        return out

    def integrate_rk4(self, x0: FloatArray, n_steps: int, step_s: float) -> FloatArray:
        """States at i * step_s, i = 0..n_steps, shape (n_steps + 1, 18).

        A wheel that stops rolling raises `SingularControlError`; a non-finite state or
        delta <= -2b raises `SimulationError`; either carries the states up to the last good step as
        ``exc.partial_states``.
        """
        states, error = integrate(self.plant, self.params, x0, n_steps, step_s)
        if error is not None:
            error.partial_states = states  # type: ignore[attr-defined]
            raise error
        return states


def integrate(plant: FloatArray, params: FloatArray, x0: FloatArray, n_steps: int,
              step_s: float) -> tuple[FloatArray, SimulationError | None]:  # fmt: skip
    """The paper's law (`params`) on eq 17 (`plant`: b, r, sigma) from x0 (18), by compiled
    fixed-step RK4: the states at i * step_s up to the last good step, and the failure that
    ended the run early (None if none)."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    states, status, n_done, t_fail, x_fail = _rk4(plant, params, x0, int(n_steps), float(step_s))
    if status == OK:
        return states, None
    return states[: n_done + 1].copy(), _error(int(status), float(t_fail), x_fail)


def _error(status: int, t: float, x: FloatArray) -> SimulationError:
    """The closed loop's failure of a status at (t, x)."""
    if status in (WHEEL1_SINGULAR, WHEEL2_SINGULAR):
        wheel = 1 if status == WHEEL1_SINGULAR else 2
        speed = float(x[8 + TH1 + wheel - 1])
        return singular_error(wheel, f"th{wheel}dot reached zero (then {speed:.3g} rad/s)", t)
    if status == COLLAPSED:
        return SimulationError(
            f"delta = {x[DELTA]:.4g} m reached -2b: the sheet between the nips has no "
            f"length left (eqs 9-12 divide by 2b + delta)",
            time_s=t,
        )
    return SimulationError("the closed-loop state became non-finite", time_s=t)


def closed_loop_initial_state(
    scenario: Scenario, plant: AnalyticPlant, controller: PaperController
) -> FloatArray:
    """The closed loop's 18 states at t = 0: the plant's `[initial]`, the filter's start."""
    return _with_filter(controller, plant.initial_state(scenario.initial))


def _with_filter(controller: PaperController, x0: FloatArray) -> FloatArray:
    z0 = controller.initial_filter_state(0.0, x0[:8], x0[8:])  # docs/model.md, correction 16
    return np.concatenate([x0, z0])


# ------------------------------------------------------------------- the sampled fast path
#: Built-in laws the compiled sampled loop runs.
LAW_PAPER, LAW_CREEP_ROBUST = 0, 1
#: Signals the compiled loop records per sample: the paper's 12, then the creep-robust 14.
N_PAPER_SIGNALS, N_ROBUST_SIGNALS = 12, 14


@register_jitable
def law_sample(
    law, params, robust, period, i, t, p, pdot, last_rates, z, observer, integral, u, sig
):
    """One sample of a built-in law, compiled: exactly the arithmetic of its Python
    controller's `step` (`controllers.paper.sampled_law`, `controllers.creep_robust.
    robust_update`), with its checks. Sample i at time t of the measured (p, pdot): writes the
    command into u (4) and the signals into sig (the `law_signal_names` layout); z (2, the DSC
    filter), observer and integral (`N_OBSERVER` and 4: the creep-robust law's) and last_rates
    (2, the rolling rates of the last sample) are the law's state, advanced in place. Returns OK,
    WHEEL1_SINGULAR or WHEEL2_SINGULAR (the caller checks that u is finite)."""
    r = params[1]
    if not r * abs(pdot[TH1]) >= MIN_ROLLING_SPEED_M_S:
        return WHEEL1_SINGULAR
    if not r * abs(pdot[TH2]) >= MIN_ROLLING_SPEED_M_S:
        return WHEEL2_SINGULAR
    if i > 0:  # a sign change between samples crossed N's singularity
        if pdot[TH1] * last_rates[0] <= 0.0:
            return WHEEL1_SINGULAR
        if pdot[TH2] * last_rates[1] <= 0.0:
            return WHEEL2_SINGULAR
    last_rates[0], last_rates[1] = pdot[TH1], pdot[TH2]
    if i == 0:  # reset: docs/model.md, correction 16, and the observer starts on w(0)
        c1, s1 = math.cos(p[PHI1]), math.sin(p[PHI1])
        c2, s2 = math.cos(p[PHI2]), math.sin(p[PHI2])
        start = paper_law(params, t, p, pdot, 0.0, 0.0, c1, s1, c2, s2, 0.0, 0.0, 0.0, 0.0)
        z[0], z[1] = start[8], start[9]
        robust_start(params, p, pdot, observer, integral)
    a = (0.0, 0.0, 0.0, 0.0)
    if law == LAW_CREEP_ROBUST:
        extra = robust_update(params, robust, t, p, pdot, observer, integral, period)
        a = (extra[0], extra[1], extra[2], extra[3])
        for j in range(4):
            sig[12 + j] = extra[6 + j]  # w
            sig[16 + j] = observer[j]  # w, low-passed
        sig[20] = extra[4]  # gamma
        sig[21] = extra[5]  # k_a
        sig[22:26] = integral
    out = sampled_law(params, t, p, pdot, z[0], z[1], period, a[0], a[1], a[2], a[3])
    for j in range(4):
        u[j] = out[j]
    for j in range(4):
        sig[j] = out[6 + j]  # v
    sig[4], sig[5] = out[10], out[11]  # phibar_dot
    sig[6], sig[7] = z[0], z[1]  # z before the update
    sig[8], sig[9] = out[12], out[13]  # the filter's rate over the period
    sig[10], sig[11] = out[14], out[15]  # S
    z[0], z[1] = out[4], out[5]
    return OK


@numba.njit(cache=True)
def _sampled_loop(law, params, robust, plant, s0, n_steps, period, n_sub):
    """A built-in law on the sampled analytic plant, compiled: exactly the arithmetic of
    `twin.engine.loop.run_loop` with the Python controller (`law_sample`,
    `twin.plants.analytic.sampled_advance`).

    Returns (p (n+1, 8), pdot (n+1, 8), u (n+1, 4), signals (n+1, k), sliding (n+1, 2),
    status, samples done, time of the failure)."""
    n_sig = N_PAPER_SIGNALS + (N_ROBUST_SIGNALS if law == LAW_CREEP_ROBUST else 0)
    ps = np.empty((n_steps + 1, 8))
    pdots = np.empty((n_steps + 1, 8))
    us = np.empty((n_steps + 1, 4))
    sig = np.empty((n_steps + 1, n_sig))
    slides = np.zeros((n_steps + 1, 2), dtype=np.bool_)
    s = s0.copy()
    u = np.zeros(4)
    rates = np.empty(s.shape[0])
    slip = np.empty(N_SLIP)
    z = np.zeros(2)
    last_rates = np.zeros(2)
    observer = np.zeros(N_OBSERVER)
    integral = np.zeros(4)
    for i in range(n_steps + 1):
        t = i * period
        status = sampled_rates(plant, s, u, rates, slip)
        if status != OK:
            return ps, pdots, us, sig, slides, PLANT_STATUS + status, i, t
        p = s[0:8]
        pdot = np.empty(8)
        pdot[0:4] = rates[0:4]
        pdot[4:8] = rates[4:8]  # the wheels as they turn (`sampled_rates`)
        status = law_sample(
            law, params, robust, period, i, t, p, pdot, last_rates, z, observer, integral, u, sig[i]
        )
        if status != OK:
            return ps, pdots, us, sig, slides, status, i, t
        ps[i] = p
        slides[i, 0], slides[i, 1] = slip[4] > 0.0, slip[5] > 0.0
        pdots[i] = pdot
        us[i] = u
        if i == n_steps:
            break
        status, sub = sampled_advance(plant, s, u, period, n_sub)
        if status != OK:
            return (
                ps,
                pdots,
                us,
                sig,
                slides,
                PLANT_STATUS + status,
                i + 1,
                t + period * sub / n_sub,
            )
    return ps, pdots, us, sig, slides, OK, n_steps + 1, n_steps * period


#: Plant statuses are reported offset by this, apart from the controller's.
PLANT_STATUS = 10
#: `law_step`'s status for a command that is not finite.
NOT_FINITE_COMMAND = -1


@numba.njit(cache=True)
def law_step(law, params, robust, period, i, t, p, pdot, last_rates, z, observer, integral, u,
             sig):  # fmt: skip
    """One sample of a built-in law for the one loop (`twin.engine.loop.run_loop`, on a
    backend that `compiles`): `law_sample`, then u checked finite. Returns the law's status,
    or `NOT_FINITE_COMMAND`."""
    status = law_sample(law, params, robust, period, i, t, p, pdot, last_rates, z, observer,
                        integral, u, sig)  # fmt: skip
    if status != OK:
        return status
    for j in range(4):
        if not math.isfinite(u[j]):
            return NOT_FINITE_COMMAND
    return OK


def run_whole(law: CompiledLaw, controller: Any, whole: WholeRun, table: SampleTable,
              sig: FloatArray, n_steps: int) -> SimulationError | None:  # fmt: skip
    """A compiled law's whole run on a plant's compiled form (`WholeRun`) in one call, for
    `twin.engine.loop.run_loop`: rows 0..done of the table (p, pdot, time, the plant's
    columns, a scene's flat section), the commands and the signals (`sig`) written as the loop
    writes them period by period, and `table.filled` set. Returns the run's failure (its rows
    up to it kept), or None."""
    if whole.kind == "continuous":
        done, error = _continuous(law, controller, whole, table, sig, n_steps)
    else:
        done, error = _sampled(law, whole, table, sig, n_steps)
    table.filled = done
    if table.scene:
        for i, p in enumerate(table.column("p")):
            table.set_section(i, flat_section(p, whole.width_m))  # as the plant draws it
    return error


def _sampled(law: CompiledLaw, whole: WholeRun, table: SampleTable, sig: FloatArray,
             n_steps: int) -> tuple[int, SimulationError | None]:  # fmt: skip
    period = whole.step_s
    ps, pdots, us, sigs, slides, status, done, t_fail = _sampled_loop(
        law.law, law.params, law.extra, whole.params, np.ascontiguousarray(whole.state),
        int(n_steps), float(period), int(whole.n_sub),
    )  # fmt: skip
    columns = {"p": ps, "pdot": pdots, "time_s": np.arange(done, dtype=float) * period,
               "sliding": slides}  # fmt: skip
    for name, (a, b) in table.columns.items():
        table.values[:done, a:b] = columns[name][:done].reshape(done, b - a)
    table.u[:done], sig[:done] = us[:done], sigs[:done]
    if status == OK:
        return done, None
    if status >= PLANT_STATUS:
        assert whole.error is not None, "a sampled plant words its own statuses"
        return done, whole.error(status - PLANT_STATUS, t_fail)
    wheel = 1 if status == WHEEL1_SINGULAR else 2
    return done, singular_error(wheel, f"th{wheel}dot reached zero or crossed it", t_fail)


def _continuous(law: CompiledLaw, controller: Any, whole: WholeRun, table: SampleTable,
                sig: FloatArray, n_steps: int) -> tuple[int, SimulationError | None]:  # fmt: skip
    if law.spec.law != "paper" or not isinstance(controller, PaperController):
        raise continuous_only_paper(law.spec.law)
    check_step(whole.step_s, min(controller.gains.tau_s))
    x0 = _with_filter(controller, whole.state)
    states, error = integrate(whole.params, law.params, x0, n_steps, whole.step_s)
    done = len(states)
    time_s = np.arange(done, dtype=float) * whole.step_s
    p, pdot, z = states[:, :8], states[:, 8:16], states[:, 16:18]
    out = controller.evaluate(time_s, p, pdot, z)  # the law along the run, batched
    for name, column in (("p", p), ("pdot", pdot), ("time_s", time_s[:, None])):
        a, b = table.columns[name]
        table.values[:done, a:b] = column
    table.u[:done] = out.u
    signals, start = out.signals(), 0
    for name, width in law.spec.signals:
        stop = start + max(width, 1)
        sig[:done, start:stop] = signals[name].reshape(done, stop - start)
        start = stop
    return done, error


#: The laws `law_sample` implements, by `KernelSpec.law`, with the signal width each writes.
LAWS = {"paper": (LAW_PAPER, N_PAPER_SIGNALS),
        "creep-robust": (LAW_CREEP_ROBUST, N_PAPER_SIGNALS + N_ROBUST_SIGNALS)}  # fmt: skip
#: The state `law_sample` advances, and its sizes (`KernelSpec.state_sizes` may omit a part
#: its law does not use).
LAW_STATE = {"z": 2, "last_rates": 2, "observer": N_OBSERVER, "integral": 4}


@dataclass(frozen=True)
class CompiledLaw:
    """A controller's `KernelSpec` as the compiled loops take it: the law's number and its
    parameters as arrays, checked against what `law_sample` implements."""

    spec: KernelSpec
    law: int
    params: FloatArray
    extra: FloatArray

    @property
    def signal_width(self) -> int:
        return self.spec.signal_width

    def signals(self, sig: FloatArray) -> dict[str, FloatArray]:
        """The named signals of `law_sample`'s rows (n, width), as the controller's own
        `step` names and shapes them."""
        out: dict[str, FloatArray] = {}
        start = 0
        for name, width in self.spec.signals:
            stop = start + max(width, 1)
            out[name] = sig[:, start].copy() if width == 0 else sig[:, start:stop].copy()
            start = stop
        return out


def compiled_law(controller: Any) -> CompiledLaw | None:
    """The controller's law for the compiled loops (`kernel()`, `KernelSpec`); None for a
    controller that offers none (it is called every period). A spec the compiled loops do
    not implement is a `ConfigError` that names it."""
    kernel = getattr(controller, "kernel", None)
    spec = kernel() if callable(kernel) else None
    if spec is None:
        return None
    if spec.law not in LAWS:
        raise ConfigError(f"compiled law {spec.law!r} is not one the compiled loops implement "
                          f"({list(LAWS)})")  # fmt: skip
    law, width = LAWS[spec.law]
    sizes = {**LAW_STATE, **spec.state_sizes}
    if sizes != LAW_STATE or spec.signal_width != width:
        raise ConfigError(
            f"compiled law {spec.law!r}: state {dict(spec.state_sizes)} and {spec.signal_width} "
            f"signal values, but the compiled law advances {LAW_STATE} and writes {width}"
        )
    return CompiledLaw(spec, law, np.array(spec.params, dtype=float),
                       np.array(spec.extra or (0.0,) * N_ROBUST, dtype=float))  # fmt: skip
