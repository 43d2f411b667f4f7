"""Sweeps at scale: one scenario varied over grids and seeded random draws, on the analytic
plant or the twin, run on this machine's cores or on a Ray cluster through the same code.

A sweep spec (TOML) names a base scenario, the plant, the varied parameters and pass/fail
criteria (`parse_spec` validates it). Runs are keyed by a hash of their full parameters;
every finished run is appended to `DIR/runs.jsonl` as it finishes, so an interrupted sweep
resumes where it stopped and a rerun of the same spec does nothing. A run that raises is a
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
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import OverrideKey, load_scenario, parse_scenario, with_overrides
from twin.errors import ConfigError, TwinError

DISTRIBUTIONS = ("uniform", "normal", "truncnormal")
CRITERIA = {
    "no_stretch": bool,
    "peak_buckle_max_m": float,
    "steer_max_deg": float,
    "final_error_x_max_m": float,
    "final_error_phi_max_rad": float,
    "final_error_delta_max_m": float,
}


def _grid_value(value: Any, where: str) -> Any:
    """A grid entry as written: an integer stays an integer (sheet.n_strips must be one), and
    a string or a boolean stays what it is for the scenario's own validation to name if it
    is wrong there; a table or a list is refused here."""
    if isinstance(value, bool | str | int | float):
        return value
    raise ConfigError(f"{where} entries must be numbers, strings or booleans, got {value!r}")


@dataclass(frozen=True)
class Vary:
    key: str  # "section.name" of the scenario
    grid: tuple[Any, ...] = ()  # as written: ints stay ints (sheet.n_strips), floats floats
    distribution: str | None = None
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan


@dataclass(frozen=True)
class Refine:
    """Bisect the pass/fail boundary along `along` for each grid value of `across`."""

    along: str
    across: str
    tolerance: float


@dataclass(frozen=True)
class SweepSpec:
    name: str
    base_text: str
    plant: str
    seed: int
    samples: int
    vary: tuple[Vary, ...]
    criteria: dict[str, Any]
    refine: Refine | None = None
    source_text: str = field(default="", repr=False)


def _need(table: dict[str, Any], key: str, where: str) -> Any:
    if key not in table:
        raise ConfigError(f"sweep spec: missing key {where}{key}")
    return table[key]


def parse_spec(text: str, origin: str = "<sweep>") -> SweepSpec:
    """Validate a sweep spec; errors name the key and the value."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: not valid TOML: {exc}") from exc
    allowed = {"name", "base", "plant", "seed", "samples", "vary", "criteria", "refine"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"{origin}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    base = load_scenario(str(_need(data, "base", "")))
    plant = data.get("plant", "analytic")
    if plant not in ("analytic", "mujoco"):
        raise ConfigError(f"{origin}: plant must be 'analytic' or 'mujoco', got {plant!r}")
    seed, samples = data.get("seed", 0), data.get("samples", 1)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"{origin}: seed must be an integer, got {seed!r}")
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise ConfigError(f"{origin}: samples must be an integer >= 1, got {samples!r}")
    base_data = tomllib.loads(base.source_text)
    vary = []
    for i, v in enumerate(data.get("vary", [])):
        where = f"vary[{i}]."
        key = str(_need(v, "key", where))
        try:
            OverrideKey.parse(key).table(base_data, create=False)
        except ConfigError as exc:
            raise ConfigError(f"{origin}: {where}key: {exc}") from None
        if "grid" in v:
            grid = v["grid"]
            if not isinstance(grid, list) or not grid:
                raise ConfigError(f"{origin}: {where}grid must be a non-empty list, got {grid!r}")
            vary.append(
                Vary(key, grid=tuple(_grid_value(g, f"{origin}: {where}grid") for g in grid))
            )
            continue
        dist = _need(v, "distribution", where)
        if dist not in DISTRIBUTIONS:
            raise ConfigError(
                f"{origin}: {where}distribution must be one of {list(DISTRIBUTIONS)}, got {dist!r}"
            )
        fields_ = {
            "uniform": ("low", "high"),
            "normal": ("mean", "std"),
            "truncnormal": ("mean", "std", "low", "high"),
        }[dist]
        values = {f: float(_need(v, f, where)) for f in fields_}
        if "std" in values and values["std"] <= 0:
            raise ConfigError(f"{origin}: {where}std must be > 0, got {values['std']!r}")
        if "low" in values and not values["low"] < values["high"]:
            raise ConfigError(
                f"{origin}: {where}low must be < high, got {values['low']!r}, {values['high']!r}"
            )
        vary.append(
            Vary(
                key,
                distribution=dist,
                low=values.get("low", math.nan),
                high=values.get("high", math.nan),
                mean=values.get("mean", math.nan),
                std=values.get("std", math.nan),
            )
        )
    criteria = dict(data.get("criteria", {}))
    for key, value in criteria.items():
        if key not in CRITERIA:
            raise ConfigError(f"{origin}: unknown criterion {key!r}; allowed: {sorted(CRITERIA)}")
        if not isinstance(value, CRITERIA[key]) and not (
            CRITERIA[key] is float and isinstance(value, int)
        ):
            raise ConfigError(
                f"{origin}: criteria.{key} must be {CRITERIA[key].__name__}, got {value!r}"
            )
    refine = None
    if "refine" in data:
        r = data["refine"]
        refine = Refine(
            str(_need(r, "along", "refine.")),
            str(_need(r, "across", "refine.")),
            float(_need(r, "tolerance", "refine.")),
        )
        grids = {v.key for v in vary if v.grid}
        if refine.along not in grids or refine.across not in grids:
            raise ConfigError(f"{origin}: refine.along and refine.across must be grid parameters")
    return SweepSpec(
        str(_need(data, "name", "")),
        base.source_text,
        plant,
        seed,
        samples,
        tuple(vary),
        criteria,
        refine,
        text,
    )


# -------------------------------------------------------------------------------- plan
def plan(spec: SweepSpec) -> list[dict[str, float]]:
    """The runs' parameters: the grids' product, times `samples` seeded random draws."""
    grids = [v for v in spec.vary if v.grid]
    randoms = [v for v in spec.vary if not v.grid]
    rng = np.random.default_rng(spec.seed)
    draws: list[dict[str, float]] = []
    for _ in range(spec.samples if randoms else 1):
        draw = {}
        for v in randoms:
            if v.distribution == "uniform":
                draw[v.key] = float(rng.uniform(v.low, v.high))
            elif v.distribution == "normal":
                draw[v.key] = float(rng.normal(v.mean, v.std))
            else:  # truncated normal by rejection, bounded
                for _ in range(10_000):
                    x = rng.normal(v.mean, v.std)
                    if v.low <= x <= v.high:
                        break
                draw[v.key] = float(np.clip(x, v.low, v.high))
        draws.append(draw)
    runs = []
    for combo in itertools.product(*[v.grid for v in grids]):
        for draw in draws:
            runs.append({**dict(zip([v.key for v in grids], combo, strict=True)), **draw})
    return runs


def run_key(spec: SweepSpec, params: dict[str, float]) -> str:
    """A hash of everything that determines a run: base scenario, plant, parameters."""
    blob = json.dumps(
        {"base": spec.base_text, "plant": spec.plant, "params": params}, sort_keys=True
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------ one run
def evaluate(criteria: dict[str, Any], s: dict[str, Any]) -> tuple[bool, list[str]]:
    """Pass/fail of a run's summary against the criteria; the reasons it failed."""
    why = []
    if criteria.get("no_stretch") and s["buckle"]["stretched"]:
        why.append("stretched")
    checks = (
        ("peak_buckle_max_m", s["buckle"]["peak_m"], "peak buckle"),
        ("steer_max_deg", math.degrees(max(s["steer_peak_rad"])), "steering"),
        ("final_error_x_max_m", abs(s["final_error"]["x_m"]), "final x"),
        ("final_error_phi_max_rad", abs(s["final_error"]["phi_rad"]), "final phi"),
        ("final_error_delta_max_m", abs(s["final_error"]["delta_m"]), "final delta"),
    )
    for key, value, label in checks:
        if key in criteria and not value <= criteria[key]:
            why.append(f"{label} {value:.4g} > {criteria[key]}")
    return not why, why


def run_one(task: tuple[str, str, dict[str, Any], dict[str, float], str]) -> dict[str, Any]:
    """One run (picklable, for any backend): (key, plant, criteria, params, base text)."""
    from twin.loop import run_analytic, run_mujoco
    from twin.summary import summarise

    key, plant, criteria, params, base_text = task
    row: dict[str, Any] = {"key": key, **params}
    start = time.perf_counter()
    try:
        scenario = parse_scenario(with_overrides(base_text, params), origin=f"run {key}")
        result = run_analytic(scenario) if plant == "analytic" else run_mujoco(scenario)
        s = summarise(result.trajectory)
        ok, why = evaluate(criteria, s)
        if result.error is not None:
            ok, why = False, [f"run failed: {result.error}", *why]
        row.update(
            {
                "completed": result.completed,
                "peak_buckle_m": s["buckle"]["peak_m"],
                "min_buckle_m": s["buckle"]["min_m"],
                "stretched": s["buckle"]["stretched"],
                "settling_x_s": s["settling_time_s"]["x"],
                "settling_delta_s": s["settling_time_s"]["delta"],
                "final_error_x_m": s["final_error"]["x_m"],
                "final_error_phi_rad": s["final_error"]["phi_rad"],
                "final_error_delta_m": s["final_error"]["delta_m"],
                "steer_peak_deg": math.degrees(max(s["steer_peak_rad"])),
                "pass": ok,
                "fail_reasons": "; ".join(why),
                "error": None if result.error is None else str(result.error),
            }
        )
    except TwinError as exc:
        row.update(
            {"completed": False, "pass": False, "fail_reasons": f"error: {exc}", "error": str(exc)}
        )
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
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap_unordered(fn, tasks, chunksize=max(1, len(tasks) // (workers * 20)))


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
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = out_dir / "runs.jsonl"
    done = {}
    if journal.exists():
        for line in journal.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["key"]] = row
    keys = [run_key(spec, p) for p in params_list]
    todo = [
        (k, spec.plant, spec.criteria, p, spec.base_text)
        for k, p in zip(keys, params_list, strict=True)
        if k not in done
    ]
    todo = list({t[0]: t for t in todo}.values())  # the same run once
    source: Iterable[dict[str, Any]] = map_tasks(run_one, todo, workers, ray_address)
    with journal.open("a") as f:
        for i, row in enumerate(source, start=1):
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            done[row["key"]] = row
            if progress:
                progress(i, len(todo))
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
    brackets = []  # [params without `along`, lo, hi, pass at lo]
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
) -> dict[str, Any]:
    params = plan(spec)
    rows = execute(
        spec, params, out_dir, workers=workers, ray_address=ray_address, progress=progress
    )
    boundary = refine_boundary(spec, rows, out_dir, workers=workers, ray_address=ray_address)
    write_table(rows, out_dir / "results.parquet")
    (out_dir / "boundary.json").write_text(json.dumps(boundary, indent=2) + "\n")
    write_report(spec, rows, boundary, out_dir)
    return {"rows": rows, "boundary": boundary}


def write_table(rows: list[dict[str, Any]], path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = sorted({k for r in rows for k in r} - {"wall_s"})
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    pq.write_table(table, path)
    return path


def write_report(
    spec: SweepSpec, rows: list[dict[str, Any]], boundary: list[dict[str, Any]], out_dir: Path
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_pass = sum(1 for r in rows if r["pass"])
    errors = [r for r in rows if r.get("error")]
    reasons: dict[str, int] = {}
    for r in rows:
        for why in filter(None, (r.get("fail_reasons") or "").split("; ")):
            label = why.split(" ")[0] if not why.startswith("run failed") else "run failed"
            reasons[label] = reasons.get(label, 0) + 1
    lines = [
        f"# Sweep `{spec.name}`",
        "",
        f"{len(rows)} runs of `{tomllib.loads(spec.base_text)['name']}` on the "
        f"{spec.plant} plant: "
        f"{n_pass} pass, {len(rows) - n_pass} fail ({len(errors)} of them raised).",
        "",
        "Criteria: " + ", ".join(f"`{k} = {v}`" for k, v in spec.criteria.items()),
        "",
        "| failure | runs |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in sorted(reasons.items())),
        "",
    ]
    grids = [v.key for v in spec.vary]
    if len(grids) >= 2:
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
                ax.plot(xs, ys, style, label=f"boundary, pass {'below' if side else 'above'}")
        ax.set_xlabel(xk)
        ax.set_ylabel(yk)
        ax.legend()
        ax.set_title("Operating envelope")
        fig.tight_layout()
        fig.savefig(out_dir / "envelope.png", dpi=110)
        plt.close(fig)
        lines += ["![envelope](envelope.png)", ""]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    peak = [r["peak_buckle_m"] * 1e6 for r in rows if r.get("peak_buckle_m") is not None]
    settle = [
        r["settling_x_s"] * 1e3
        for r in rows
        if r.get("settling_x_s") is not None and math.isfinite(r["settling_x_s"])
    ]
    axes[0].hist(peak, bins=40)
    axes[0].set_xlabel("peak buckle [um]")
    axes[1].hist(settle, bins=40)
    axes[1].set_xlabel("settling time of x [ms]")
    for ax in axes:
        ax.set_ylabel("runs")
    fig.tight_layout()
    fig.savefig(out_dir / "histograms.png", dpi=110)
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
