"""Sweeps at scale: one scenario varied over grids and seeded random draws, on the analytic
plant or the twin, run on this machine's cores or on a Ray cluster through the same code.

A sweep spec (TOML) names a base scenario, the plant, the varied parameters and, optionally,
`[[requirements]]` that replace the base's own (`parse_spec` validates it); each run is judged
as `twin run` judges it, by its requirements and its validity (`verdict`). Runs are keyed by
a hash of their full parameters and requirements; every finished run is appended to
`DIR/runs.jsonl` as it finishes, so an interrupted sweep resumes where it stopped and a rerun
of the same spec does nothing. A run that raises is a
row with its error. `DIR/results.parquet` holds one row per run in the order of the plan
(hence the same table whatever the worker count or completion order), `DIR/report.md` the
pass/fail map, histograms and the envelope's boundary found by bisection.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import multiprocessing
import time
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np
from msgspec import Meta

from twin.config import (
    OverrideKey,
    Scenario,
    load_scenario,
    parse_scenario,
    scenario_with_overrides,
    with_overrides,
)
from twin.core.errors import ConfigError, TwinError
from twin.core.schema import (
    Finite,
    Positive,
    Table,
    Text,
    convert,
    json_text,
    parse_toml,
    to_builtins,
    within_bounds,
)
from twin.engine.budget import MAX_RUNS, check_runs
from twin.outputs.outdir import OutputDir, read_journal
from twin.records.requirements import (
    VALIDITY,
    Requirement,
    check_requirements,
    invalid_because,
    with_validity,
)
from twin.records.summary import Summary

#: What a grid may hold: a value as the scenario's key takes it (an integer stays an integer,
#: sheet.n_strips must be one), checked against the base scenario when the spec is read.
GridValue = bool | int | float | str


class Vary(Table, frozen=True):
    """One varied key: a `grid` of values, or a seeded random `distribution` ("uniform": low,
    high; "normal": mean, std; "truncnormal": mean, std, low, high)."""

    key: Text  # a key of the scenario, as overrides name it ("section.name", "section.k[i]")
    grid: Annotated[tuple[GridValue, ...], Meta(min_length=1)] | None = None
    distribution: Literal["uniform", "normal", "truncnormal"] | None = None
    low: Finite | None = None
    high: Finite | None = None
    mean: Finite | None = None
    std: Positive | None = None

    def draw(self, rng: np.random.Generator) -> float:
        """One seeded draw of the distribution (checked by `_check_vary`: its keys are set)."""
        low, high = _given(self.low), _given(self.high)
        mean, std = _given(self.mean), _given(self.std)
        if self.distribution == "uniform":
            return float(rng.uniform(low, high))
        if self.distribution == "normal":
            return float(rng.normal(mean, std))
        for _ in range(10_000):  # truncated normal by rejection, bounded
            x = rng.normal(mean, std)
            if low <= x <= high:
                break
        return float(np.clip(x, low, high))


def _given(value: float | None) -> float:
    return math.nan if value is None else value


#: The keys each distribution needs.
DISTRIBUTION_KEYS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
}


class Refine(Table, frozen=True):
    """Bisect the pass/fail boundary along `along` for each grid value of `across`."""

    along: Text
    across: Text
    tolerance: Positive


class SweepFile(Table, frozen=True):
    """A sweep spec as written."""

    name: Text
    base: Text  # a shipped scenario's name or a scenario file's path
    plant: Literal["analytic", "mujoco"] = "analytic"
    seed: int = 0
    samples: Annotated[int, Meta(ge=1)] = 1
    vary: tuple[Vary, ...] = ()
    #: Replace the base scenario's own `[[requirements]]` when stated (the same tables as a
    #: scenario's); each run is judged by these and the run's validity, as `twin run` judges.
    requirements: tuple[Requirement, ...] = ()
    refine: Refine | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec with its base scenario's text (what every run overrides)."""

    name: str
    base_text: str
    plant: str
    seed: int
    samples: int
    vary: tuple[Vary, ...]
    #: What every run is judged by (`SweepFile.requirements`, or the base's own).
    requirements: tuple[Requirement, ...]
    refine: Refine | None = None
    source_text: str = field(default="", repr=False)


def _check_vary(i: int, v: Vary, base_text: str) -> None:
    """A varied key must be a key of the base scenario; a grid must hold values or a
    distribution the keys it needs, each value one that the scenario accepts."""
    where = f"vary[{i}]"
    try:
        OverrideKey.parse(v.key).container(tomllib.loads(base_text), create=False)
    except ConfigError as exc:
        raise ConfigError(f"{where}.key: {exc}") from None
    if (v.grid is None) == (v.distribution is None):
        raise ConfigError(f"{where} needs either grid or distribution (key {v.key!r})")
    if v.distribution is not None:
        needed = DISTRIBUTION_KEYS[v.distribution]
        for name in ("low", "high", "mean", "std"):
            given = getattr(v, name) is not None
            if given != (name in needed):
                state = "missing" if not given else "not used by this distribution"
                raise ConfigError(f"{where}.{name} is {state} ({v.distribution!r} takes {needed})")
        if v.low is not None and v.high is not None and not v.low < v.high:
            raise ConfigError(f"{where}.low must be < high, got {v.low!r}, {v.high!r}")
    # Every value the spec states must be one the scenario accepts: each grid entry, and a
    # distribution's bounds (or a normal's mean); a draw outside the key's declared bounds is
    # redrawn (`plan`), one that breaks a rule across keys is a run with its error.
    stated: list[Any] = (
        list(v.grid or ())
        if v.grid is not None
        else [x for x in (v.low, v.high) if x is not None] or [v.mean]
    )
    for j, value in enumerate(stated):
        what = f"{where}.grid[{j}]" if v.grid is not None else where
        try:
            text = with_overrides(base_text, {v.key: value})
            scenario = parse_scenario(text, origin=f"{v.key} = {value!r}")
            if v.key.startswith("controller."):
                from twin.engine.guard import build_controller

                build_controller(scenario)
        except ConfigError as exc:
            raise ConfigError(f"{what}: {exc}") from None


def parse_spec(text: str, origin: str = "<sweep>") -> SweepSpec:
    """Check a sweep spec against its declaration; errors name the key and the value."""
    data = parse_toml(text, origin)
    try:
        if "criteria" in data:
            raise ConfigError(
                "[criteria] is gone: a sweep states [[requirements]] tables, as a scenario "
                "does (name, metric, max / min / abs_max / equals; docs/sweeps.md)"
            )
        spec = convert(data, SweepFile)
        check_requirements(spec.requirements)
        base = load_scenario(spec.base)
        try:  # what `twin run` of the base would refuse, refused before any run
            from twin.pipeline import prepare

            prepare(base, spec.plant)
        except ConfigError as exc:
            raise ConfigError(f"base {spec.base!r}: {exc}") from None
        for i, v in enumerate(spec.vary):
            _check_vary(i, v, base.source_text)
        if spec.refine is not None:
            grids = {v.key for v in spec.vary if v.grid}
            if spec.refine.along not in grids or spec.refine.across not in grids:
                raise ConfigError("refine.along and refine.across must be grid parameters")
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    return SweepSpec(
        spec.name,
        base.source_text,
        spec.plant,
        spec.seed,
        spec.samples,
        spec.vary,
        spec.requirements or base.requirements,
        spec.refine,
        text,
    )


# -------------------------------------------------------------------------------- plan
#: A draw outside its key's declared bounds is redrawn; this many refusals in a row for one
#: key stops the plan (the distribution hardly reaches the valid range).
MAX_REDRAWS = 1000


def run_count(spec: SweepSpec) -> int:
    """How many runs `plan` makes, without making them."""
    count = math.prod(len(v.grid) for v in spec.vary if v.grid is not None)
    return count * (spec.samples if any(v.grid is None for v in spec.vary) else 1)


def plan(spec: SweepSpec) -> list[dict[str, Any]]:
    """The runs' parameters: the grids' product, times `samples` seeded random draws."""
    return plan_and_refusals(spec)[0]


def plan_and_refusals(spec: SweepSpec) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """`plan`, and per random key how many draws fell outside its declared bounds (a normal
    radius drawn negative) and were drawn again: the stated policy, counted in the report."""
    grids = [v for v in spec.vary if v.grid is not None]
    randoms = [v for v in spec.vary if v.grid is None]
    rng = np.random.default_rng(spec.seed)
    accepts = {v.key: within_bounds(Scenario, v.key) for v in randoms}
    refused = dict.fromkeys(accepts, 0)
    draws: list[dict[str, float]] = []
    for _ in range(spec.samples if randoms else 1):
        draw = {}
        for v in randoms:
            for _ in range(MAX_REDRAWS):
                value = v.draw(rng)
                if accepts[v.key](value):
                    break
                refused[v.key] += 1
            else:
                raise ConfigError(
                    f"vary {v.key!r}: {MAX_REDRAWS} draws in a row fell outside the key's "
                    f"valid range; the distribution hardly reaches it"
                )
            draw[v.key] = value
        draws.append(draw)
    runs: list[dict[str, Any]] = []
    for combo in itertools.product(*[v.grid or () for v in grids]):
        for draw in draws:
            runs.append({**dict(zip([v.key for v in grids], combo, strict=True)), **draw})
    return runs, refused


def run_key(spec: SweepSpec, params: dict[str, float]) -> str:
    """A hash of everything that determines a run and its verdict: base scenario, plant,
    parameters, requirements."""
    blob = json.dumps(
        {"base": spec.base_text, "plant": spec.plant, "params": params,
         "requirements": to_builtins(spec.requirements)},
        sort_keys=True,
    )  # fmt: skip
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------ one run
def verdict(summary: Summary) -> tuple[bool, list[str], list[str]]:
    """A run's pass/fail as `twin run` judges it: every requirement met and the run complete
    and valid (`twin.records.requirements.with_validity`). Also what it failed, for the report's
    count (each requirement by its name, an invalid run by each thing that made it invalid: "the
    sheet was stretched", "wheel 2 steered past 90 deg"; a run that did not complete fails on
    that alone), and each failed verdict with its reason."""
    verdicts = with_validity(summary.requirements, summary)
    failed = [v for v in verdicts if not v.passed]
    if not summary.completed:
        return False, ["did not complete"], [f"{v.name}: {v.reason}" for v in failed[-1:]]
    labels = [v.name for v in failed if v.name != VALIDITY]
    if any(v.name == VALIDITY for v in failed):
        labels += [why.split(" (")[0] for why in invalid_because(summary)] or ["not valid"]
    return not failed, labels, [f"{v.name}: {v.reason}" for v in failed]


def run_one(task: tuple[str, str, tuple[Requirement, ...], dict[str, Any], str]) -> dict[str, Any]:
    """One run (picklable, for any backend): (key, plant, requirements, params, base text)."""
    from twin.engine.loop import run_analytic, run_mujoco
    from twin.outputs.report import run_summary

    key, plant, requirements, params, base_text = task
    row: dict[str, Any] = {"key": key, **params}
    start = time.perf_counter()
    try:
        scenario = scenario_with_overrides(base_text, params, f"run {key}", with_text=False)
        scenario = msgspec.structs.replace(scenario, requirements=requirements)
        result = run_analytic(scenario) if plant == "analytic" else run_mujoco(scenario)
        s = run_summary(result)
        ok, failed, why = verdict(s)
        nan = math.nan
        row.update(
            {
                "completed": result.completed,
                "peak_buckle_m": s.buckle.peak_m,
                "min_buckle_m": s.buckle.min_m,
                "stretched": s.buckle.stretched,
                "settling_x_s": nan if s.settling_time_s.x is None else s.settling_time_s.x,
                "settling_delta_s": (
                    nan if s.settling_time_s.delta is None else s.settling_time_s.delta
                ),
                "final_error_x_m": s.final_error.x_m,
                "final_error_phi_rad": s.final_error.phi_rad,
                "final_error_delta_m": s.final_error.delta_m,
                "steer_peak_deg": math.degrees(max(s.steer_peak_rad)),
                "pass": ok,
                "failed": "; ".join(failed),
                "fail_reasons": "; ".join(why),
                "error": None if result.error is None else str(result.error),
            }
        )
    except TwinError as exc:
        row.update(
            {"completed": False, "pass": False, "failed": "error",
             "fail_reasons": f"error: {exc}", "error": str(exc)}
        )  # fmt: skip
    row["wall_s"] = time.perf_counter() - start
    return row


# ----------------------------------------------------------------------------- backends
def map_tasks(fn: Callable[[Any], dict[str, Any]], tasks: list[Any], workers: int = 2,
              ray_address: str | None = None) -> Iterator[dict[str, Any]]:  # fmt: skip
    """The one process pool of the project: `fn` over `tasks` on `workers` local processes
    (spawned: numba and MuJoCo are not fork-safe) or on a Ray cluster; results as they come,
    in any order. `fn` must be picklable (a module-level function). Sweeps and studies run
    through it."""
    if ray_address:
        return _ray(fn, tasks, ray_address)
    return _local(fn, tasks, workers)


def _local(fn: Callable[[Any], dict[str, Any]], tasks: list[Any],
           workers: int) -> Iterator[dict[str, Any]]:  # fmt: skip
    if workers == 1 or len(tasks) <= 1:  # a pool's start (~2 s) is not worth one run
        yield from map(fn, tasks)
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(workers, initializer=_leave_interrupts_to_the_parent) as pool:
        yield from pool.imap_unordered(fn, tasks, chunksize=max(1, len(tasks) // (workers * 20)))


def _leave_interrupts_to_the_parent() -> None:
    """Workers ignore Ctrl-C (the terminal sends it to the whole process group): the parent
    stops the pool and reports the interruption once, without a traceback per worker."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ray(fn: Callable[[Any], dict[str, Any]], tasks: list[Any],
         address: str) -> Iterator[dict[str, Any]]:  # fmt: skip
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            "--ray needs the optional dependency: pip install 'nipstwin[ray]'"
        ) from exc
    started = not ray.is_initialized()
    if started:
        ray.init(
            address=None if address == "local" else address,
            ignore_reinit_error=True,
            log_to_driver=False,
        )
    remote = ray.remote(fn)
    pending = [remote.remote(t) for t in tasks]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=min(len(pending), 16))
            yield from ray.get(done)
    finally:
        if started and address == "local":
            ray.shutdown()


def _keyed(task: tuple[Callable[[Any], dict[str, Any]], str, Any]) -> dict[str, Any]:
    fn, key, arg = task
    return {**fn(arg), "key": key}


def journalled(
    journal: Path,
    tasks: dict[str, Any],
    fn: Callable[[Any], dict[str, Any]],
    *,
    workers: int = 2,
    ray_address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """The one journal of sweeps and studies: every task (key -> `fn`'s argument; the key a
    hash of all its result depends on) run once. Rows the journal (`journal`, JSON lines)
    holds are read back; the rest run through `map_tasks` and are appended as they finish,
    each flushed, NaN written as null and read back as a resumed row reads (so a resumed
    table equals a fresh one). Returns key -> row (each with its "key")."""
    done = {row["key"]: row for row in read_journal(journal) if "key" in row}
    todo = [(fn, key, arg) for key, arg in tasks.items() if key not in done]
    with journal.open("a") as f:
        for i, row in enumerate(map_tasks(_keyed, todo, workers, ray_address), start=1):
            line = json_text(row, indent=None)  # NaN as null, as every JSON the twin writes
            f.write(line + "\n")
            f.flush()
            done[row["key"]] = json.loads(line)
            if progress:
                progress(i, len(todo), str(row.get("name", row["key"])))
    return done


def execute(
    spec: SweepSpec,
    params_list: list[dict[str, float]],
    out_dir: Path,
    *,
    workers: int = 2,
    ray_address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run what the journal does not hold yet; return every row of `params_list` in order."""
    keys = [run_key(spec, p) for p in params_list]
    tasks = {k: (k, spec.plant, spec.requirements, p, spec.base_text)
             for k, p in zip(keys, params_list, strict=True)}  # fmt: skip

    def counted(done: int, total: int, _: str) -> None:
        if progress is not None:
            progress(done, total)

    done = journalled(out_dir / "runs.jsonl", tasks, run_one, workers=workers,
                      ray_address=ray_address, progress=counted)  # fmt: skip
    return [done[k] for k in keys]


# ------------------------------------------------------------------------------ envelope
def refine_boundary(
    spec: SweepSpec, rows: list[dict[str, Any]], out_dir: Path, **run_kw: Any
) -> list[dict[str, Any]]:
    """For each grid value of `across`, bisect between the grid neighbours along `along`
    whose pass/fail differ, to `tolerance`; all brackets advance together, one batch of runs
    a round. Returns the boundary points."""
    if spec.refine is None:
        return []
    r = spec.refine
    others = sorted({v.key for v in spec.vary} - {r.along, r.across})
    brackets: list[list[Any]] = []  # [params without `along`, lo, hi, pass at lo]
    by_across: dict[float, list[dict[str, Any]]] = {}
    for row in rows:
        by_across.setdefault(row[r.across], []).append(row)
    for across, group in sorted(by_across.items()):
        group = sorted(group, key=lambda g: g[r.along])
        for a, b in itertools.pairwise(group):
            if a["pass"] != b["pass"] and all(a[o] == b[o] for o in others):
                fixed = {r.across: across, **{o: a[o] for o in others}}
                brackets.append([fixed, a[r.along], b[r.along], a["pass"]])
    while any(hi - lo > r.tolerance for _, lo, hi, _ in brackets):
        open_ = [br for br in brackets if br[2] - br[1] > r.tolerance]
        mids = [{**br[0], r.along: 0.5 * (br[1] + br[2])} for br in open_]
        for br, row in zip(open_, execute(spec, mids, out_dir, **run_kw), strict=True):
            if row["pass"] == br[3]:
                br[1] = row[r.along]
            else:
                br[2] = row[r.along]
    return [
        {**fixed, r.along: 0.5 * (lo + hi), "from_pass": lo_pass, "bracket": [lo, hi]}
        for fixed, lo, hi, lo_pass in brackets
    ]


# -------------------------------------------------------------------------------- sweep
def sweep(
    spec: SweepSpec,
    out_dir: Path,
    *,
    workers: int = 2,
    ray_address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    force: bool = False,
    max_runs: int = MAX_RUNS,
) -> dict[str, Any]:
    """Run the spec into `out_dir` (`twin.outputs.outdir.OutputDir`: a fresh directory, or one this
    spec ran into before, which it resumes from its journal `runs.jsonl`)."""
    check_runs(run_count(spec), max_runs)
    identity = {"spec": spec_hash(spec)}
    with OutputDir(out_dir, "sweep", identity, force=force, in_place=("runs.jsonl",)) as out:
        params, refused = plan_and_refusals(spec)
        run_kw: dict[str, Any] = {"workers": workers, "ray_address": ray_address}
        rows = execute(spec, params, out.path, progress=progress, **run_kw)
        boundary = refine_boundary(spec, rows, out.path, **run_kw)
        write_table(rows, out.staging / "results.parquet")
        (out.staging / "boundary.json").write_text(json_text(boundary) + "\n")
        write_report(spec, rows, boundary, out.staging, refused)
    return {"rows": rows, "boundary": boundary, "refused_draws": refused}


def spec_hash(spec: SweepSpec) -> str:
    """What a sweep directory's results depend on: the spec and its base scenario's text."""
    blob = json.dumps({"spec": spec.source_text, "base": spec.base_text}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def write_table(rows: list[dict[str, Any]], path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = sorted({k for r in rows for k in r} - {"wall_s"})
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    pq.write_table(table, path)
    return path


def _histogram(ax: Any, values: list[Any], scale: float, label: str) -> None:
    """A histogram of the finite values (a run that raised has none); values too close
    together for 40 distinct bins (or a single value) in one bin."""
    finite = np.array([v for v in values if isinstance(v, int | float) and math.isfinite(v)])
    ax.set_xlabel(label)
    ax.set_ylabel("runs")
    if finite.size == 0:
        ax.text(0.5, 0.5, "no run has this figure", ha="center", transform=ax.transAxes)
        return
    finite = finite * scale
    spread = float(np.ptp(finite))
    tiny = spread <= 1e-9 * max(float(np.max(np.abs(finite))), 1e-300)
    ax.hist(finite, bins=1 if tiny else 40)
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # runs are counted, never fractions


def draw_envelope(spec: SweepSpec, rows: list[dict[str, Any]],
                  boundary: list[dict[str, Any]]) -> Any:  # fmt: skip
    """The pass/fail map over the first two varied keys (the refined pair, x along the
    bisection) and the bisected boundary, its legend beside the map."""
    import matplotlib.pyplot as plt

    grids = [v.key for v in spec.vary]
    xk, yk = (spec.refine.along, spec.refine.across) if spec.refine else (grids[0], grids[1])
    fig, ax = plt.subplots(figsize=(6.5, 5))
    for ok, colour, label in ((True, "tab:green", "pass"), (False, "tab:red", "fail")):
        pts = [(r[xk], r[yk]) for r in rows if r["pass"] == ok and xk in r and yk in r]
        if pts:
            xs_, ys_ = zip(*pts, strict=True)
            ax.scatter(xs_, ys_, c=colour, s=14, label=label)
    for side, style in ((True, "k.-"), (False, "k.--")):  # the two edges of the envelope
        edge = sorted((b[yk], b[xk]) for b in boundary if b["from_pass"] == side)
        if edge:
            ys, xs = zip(*edge, strict=True)
            where = "smaller" if side else "larger"  # bisected along x: pass on that side
            ax.plot(xs, ys, style, label=f"boundary (pass at {where} {xk})")
    ax.set_xlabel(xk)
    ax.set_ylabel(yk)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8,
              frameon=False)  # fmt: skip
    ax.set_title("Operating envelope")
    return fig


def draw_histograms(rows: list[dict[str, Any]]) -> Any:
    """Peak buckle and settling time of x over the runs (whole run counts)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    panels = (("peak_buckle_m", 1e6, "peak buckle [um]"),
              ("settling_x_s", 1e3, "settling time of x [ms]"))  # fmt: skip
    for ax, (key, scale, label) in zip(axes, panels, strict=True):
        _histogram(ax, [r.get(key) for r in rows], scale, label)
    return fig


def write_report(
    spec: SweepSpec,
    rows: list[dict[str, Any]],
    boundary: list[dict[str, Any]],
    out_dir: Path,
    refused: dict[str, int] | None = None,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_pass = sum(1 for r in rows if r["pass"])
    errors = [r for r in rows if r.get("error")]
    reasons: dict[str, int] = {}
    for r in rows:
        for label in filter(None, (r.get("failed") or "").split("; ")):
            reasons[label] = reasons.get(label, 0) + 1
    lines = [
        f"# Sweep `{spec.name}`",
        "",
        f"{len(rows)} runs of `{tomllib.loads(spec.base_text)['name']}` on the "
        f"{spec.plant} plant: "
        f"{n_pass} pass, {len(rows) - n_pass} fail ({len(errors)} of them raised).",
        "",
        "Each run is judged by its validity and: "
        + (
            "; ".join(f"{r.name} (`{r.metric}` {r.describe()})" for r in spec.requirements)
            or "no requirement"
        ),
        "",
        *(
            [
                "Draws outside a key's valid range, redrawn (the policy): "
                + ", ".join(f"`{k}` {n}" for k, n in sorted(refused.items())),
                "",
            ]
            if refused and any(refused.values())
            else []
        ),
        "| failure | runs |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in sorted(reasons.items())),
        "",
    ]
    if len([v.key for v in spec.vary]) >= 2:
        fig = draw_envelope(spec, rows, boundary)
        fig.savefig(out_dir / "envelope.png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        lines += ["![envelope](envelope.png)", ""]
    fig = draw_histograms(rows)
    fig.savefig(out_dir / "histograms.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    lines += ["![histograms](histograms.png)", ""]
    if boundary and spec.refine is not None:
        lines += [
            "## Envelope boundary (bisection)",
            "",
            f"| {spec.refine.across} | {spec.refine.along} | bracket | pass side |",
            "|---|---|---|---|",
        ]
        for b in boundary:
            lines.append(
                f"| {b[spec.refine.across]:.6g} | {b[spec.refine.along]:.6g} | "
                f"[{b['bracket'][0]:.6g}, {b['bracket'][1]:.6g}] | "
                f"{'below' if b['from_pass'] else 'above'} |"
            )
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
