"""Many bags at once on Dask: ``ridepsd bag analyze-many 'GLOB' --out DIR``.

One task per bag, running exactly :func:`ridepsd_ros.bags.analyze_bag` and
:func:`ridepsd_ros.bags.plot_analysis` as ``ridepsd bag analyze`` does, into
``DIR/<bag key>/analysis`` (+ ``.csv``, ``.json``, ``.png``); a bag is finished when its
``done.json`` exists (written last), so a rerun skips it. A failed bag leaves
``error.txt`` with the reason, and the others go on; a rerun tries it again.

The predictor cache is filled first (missing speeds as Dask tasks too); each worker
process then loads it once and keeps it for all the bags it analyses. The fleet summary
(``fleet_summary.json``, ``fleet_summary.csv``, ``fleet_overview.png``) gives, per bag and
quantity (period-mean std per channel, comfort indices, expected unloading peak), the
maximum, the 50th and 95th percentiles over the bag's publications, and the time spent
above the limits (each publication holds until the next one).
"""

from __future__ import annotations

import csv
import glob
import json
import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ridepsd.app.fleet import dask_client
from ridepsd.indicators import limits
from ridepsd.indicators.ride import COMFORT_TOPICS
from ridepsd.online.config import MonitorConfig
from ridepsd.online.predictor import Predictor, PredictorConfig, precompute_speed
from ridepsd.online.session import build_predictor
from ridepsd.online.workers import single_blas_thread

from .bags import BagError, analyze_bag, plot_analysis
from .measured_bags import with_bag_inputs

__all__ = ["FleetLimits", "FleetReport", "analyze_many", "bag_key"]

_PREDICTORS: dict = {}  # per worker process: (config, cache dir) -> loaded Predictor


@dataclass(frozen=True)
class FleetLimits:
    """Limits of the "time above" columns: Sperling Wz and expected peak dP/P0."""

    sperling_wz: float = limits.SPERLING_WZ
    unloading_ratio_peak: float = limits.UNLOADING_RATIO


@dataclass
class FleetReport:
    """What a run did: keys of bags analysed now, skipped as finished, failed (with the
    error), and the summary written."""

    analysed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


def bag_key(path: str | Path, root: Path) -> str:
    """A folder name for a bag, unique within one glob: its path relative to ``root``
    with separators and odd characters replaced."""
    relative = os.path.relpath(Path(path).resolve(), root.resolve())
    return re.sub(r"[^A-Za-z0-9._-]+", "_", relative).strip("_.") or "bag"


def _predictor(config: MonitorConfig) -> Predictor:
    key = tuple(sorted(config.values.items()))
    if key not in _PREDICTORS:
        predictor = build_predictor(config).prepare()
        if not predictor.ready:
            raise RuntimeError("the predictor cache is incomplete on this worker")
        _PREDICTORS[key] = predictor
    return _PREDICTORS[key]


def precompute_one(params, config: PredictorConfig, speed_kmh: float, cache_dir: str) -> float:
    """Task body: one grid speed into the shared cache, on one BLAS thread."""
    single_blas_thread()
    return precompute_speed(params, config, speed_kmh, cache_dir)


def _is_bag(path: Path) -> bool:
    """A rosbag2 folder (metadata.yaml inside) or a single MCAP file."""
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix == ".mcap"


def analyze_one(bag: str, target: str, config: MonitorConfig, topics: dict):
    """Task body: analyse one bag into ``target`` (a folder); returns the done record or
    raises. Clears what an earlier failed attempt left there. One BLAS thread, as the
    precompute's workers (a worker per core already)."""
    single_blas_thread()
    target_dir = Path(target)
    if target_dir.exists():
        shutil.rmtree(target_dir)
    target_dir.mkdir(parents=True)
    out = target_dir / "analysis"
    try:
        bag_config = with_bag_inputs(config.changed(), bag)
        analysis = analyze_bag(bag, out, _predictor(config), config=bag_config, **topics)
        plot_analysis(analysis, f"{out}.png")
    except Exception as error:
        (target_dir / "error.txt").write_text(f"{type(error).__name__}: {error}\n")
        raise
    record = {"bag": bag, "publications": len(analysis.rows), "counts": analysis.counts}
    partial = target_dir / "done.json.partial"
    partial.write_text(json.dumps(record, indent=1))
    partial.rename(target_dir / "done.json")
    return record


def analyze_many(
    pattern: str,
    out_dir: str | Path,
    config: MonitorConfig,
    scheduler: str | None = None,
    workers: int | None = None,
    topics: dict | None = None,
    limits: FleetLimits | None = None,
    progress=None,
) -> FleetReport:
    """Analyse every bag matching ``pattern`` (see the module docstring).

    ``config``: the node's settings (a measured bag adds its measured channels when
    ``config`` names none); ``topics``: ``speed_topic`` and ``class_topic`` of
    :func:`analyze_bag`;
    ``progress(done, total)`` after each bag. Raises BagError when nothing matches.
    """
    bags = sorted(p for p in glob.glob(pattern) if _is_bag(Path(p)))
    if not bags:
        raise BagError(f"no bag matches {pattern!r}")
    root = Path(os.path.commonpath([str(Path(b).resolve().parent) for b in bags]))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = {b: bag_key(b, root) for b in bags}
    if len(set(keys.values())) != len(keys):
        raise BagError("two bags map to the same output folder; use a narrower pattern")
    todo = [b for b in bags if not (out / keys[b] / "done.json").exists()]
    report = FleetReport(skipped=[keys[b] for b in bags if b not in todo])
    if todo:
        with dask_client(scheduler, workers) as client:  # explains a missing Dask
            _precompute_on(client, build_predictor(config))
            tasks = {bag: (str(out / keys[bag]), config, topics or {}) for bag in todo}
            _analyze_on(client, tasks, keys, report, progress)
    report.summary = write_summary(out, keys, report.failed, limits or FleetLimits())
    return report


def _precompute_on(client, predictor: Predictor) -> None:
    """The predictor's missing speeds into its cache, a task each; a failure stops the
    run (no bag could be analysed)."""
    cache = str(predictor.cache.directory)
    missing = predictor.missing_speeds_kmh()
    client.gather(
        [
            client.submit(
                precompute_one, predictor.params, predictor.config, kmh, cache, pure=False
            )
            for kmh in missing
        ]
    )


def _analyze_on(client, tasks: dict, keys: dict, report: FleetReport, progress) -> None:
    """One task per bag (bag -> arguments of :func:`analyze_one`); a bag's failure is
    reported and does not stop the others."""
    import distributed

    futures = {client.submit(analyze_one, bag, *a, pure=False): bag for bag, a in tasks.items()}
    for done, future in enumerate(distributed.as_completed(futures), start=1):
        bag = futures[future]
        try:
            future.result()
            report.analysed.append(keys[bag])
        except Exception as error:  # one bag's failure does not stop the others
            report.failed[keys[bag]] = f"{type(error).__name__}: {error}"
        if progress is not None:
            progress(done, len(futures))


def _quantities(rows: list[dict]) -> list[str]:
    names = [k for k in rows[0] if k.endswith("_std_mean")] if rows else []
    return [*names, *COMFORT_TOPICS, "unloading_ratio_peak"]


def _bag_summary(csv_path: Path, limits: FleetLimits) -> dict:
    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    times = np.array([float(r["time_s"]) for r in rows])
    held = np.diff(times, append=times[-1]) if rows else times  # each value until the next
    out = {"publications": len(rows), "duration_s": float(times[-1] - times[0]) if rows else 0.0}
    per_quantity = {}
    for name in _quantities(rows):
        values = np.array([float(r[name]) if r.get(name) else np.nan for r in rows])
        known = values[np.isfinite(values)]
        if not known.size:
            continue
        entry = {
            "max": float(known.max()),
            "p50": float(np.percentile(known, 50)),
            "p95": float(np.percentile(known, 95)),
        }
        limit = getattr(limits, name, None)
        if limit is not None:
            entry["limit"] = limit
            entry["time_above_limit_s"] = float(held[np.nan_to_num(values) > limit].sum())
        per_quantity[name] = entry
    out["quantities"] = per_quantity
    return out


def write_summary(out: Path, keys: dict, failed: dict, limits: FleetLimits) -> dict:
    """Write fleet_summary.json/.csv and fleet_overview.png over every finished bag."""
    bags, errors = {}, {}
    for bag, key in keys.items():
        folder = out / key
        if (folder / "done.json").exists():
            bags[key] = {"bag": bag, **_bag_summary(folder / "analysis.csv", limits)}
        else:
            error_file = folder / "error.txt"
            reason = failed.get(key) or (
                error_file.read_text().strip() if error_file.exists() else "not analysed"
            )
            errors[key] = {"bag": bag, "error": reason}
    summary = {"bags": bags, "failed": errors}
    (out / "fleet_summary.json").write_text(json.dumps(summary, indent=1))
    with (out / "fleet_summary.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["bag", "quantity", "max", "p50", "p95", "limit", "time_above_limit_s"])
        for key, entry in bags.items():
            for name, q in entry["quantities"].items():
                writer.writerow(
                    [
                        key,
                        name,
                        q["max"],
                        q["p50"],
                        q["p95"],
                        q.get("limit", ""),
                        q.get("time_above_limit_s", ""),
                    ]
                )
        for key, entry in errors.items():
            writer.writerow([key, "error", "", "", "", "", entry["error"]])
    if bags:
        _overview(out / "fleet_overview.png", bags, errors)
    return summary


def _overview(path: Path, bags: dict, errors: dict) -> None:
    """Per bag: Sperling Wz and expected peak dP/P0 as p50-p95 bars with the maximum."""
    from ridepsd.results import pyplot

    plt = pyplot(headless=True)
    names = list(bags)
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.45 * len(names) + 1.8), sharey=True)
    for ax, (quantity, label) in zip(
        axes,
        (("sperling_wz", "Sperling Wz"), ("unloading_ratio_peak", "expected peak dP/P0")),
        strict=True,
    ):
        for i, key in enumerate(names):
            q = bags[key]["quantities"].get(quantity)
            if q is None:
                continue
            ax.plot([q["p50"], q["p95"]], [i, i], lw=6, color="C0", solid_capstyle="butt")
            ax.plot(q["max"], i, "k|", ms=12)
            if "limit" in q:
                ax.axvline(q["limit"], color="r", lw=0.8, ls="--")
        ax.set_xlabel(f"{label} (bar: p50-p95, tick: max; dashed: limit)")
        ax.grid(True, lw=0.3)
    axes[0].set_yticks(range(len(names)), names, fontsize=7)
    title = f"{len(bags)} bags analysed"
    if errors:
        title += f", {len(errors)} failed: " + ", ".join(errors)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
