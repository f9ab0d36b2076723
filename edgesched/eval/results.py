"""The tables of ``edgesched eval``: CSV columns, reading and writing them, the aggregate
(mean / std over seeds per method × load) and the result of a run."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from edgesched.eval.methods import fmt_load

CSV_COLUMNS = ("method", "load_mb", "seed", "success_rate", "mean_delay_s", "energy_flight_j", "energy_compute_j",
               "energy_comm_j", "objective", "coverage_metric")
FLEET_COLUMNS = ("vehicles", "uavs")   # results.csv: after CSV_COLUMNS; per_slot.csv: last
EXTRA_COLUMNS = ("weighted_energy", "tasks", "slots", "mean_normalized_delay", "objective_without_macro",
                 "covered_vehicles", "double_covered", "trajectory_fallbacks", "macro_calls", "macro_kept",
                 "checker_accepted", "checker_rejected", "input_errors", "local_share", "uav_share", "bs_share",
                 "bs_load_mb", "bs_over_capacity_mb", "failed_late_local", "failed_late_uav", "failed_late_bs",
                 "mean_t_local_s", "mean_t_uav_s", "mean_t_bs_s", "trajectory", "resources", "offload", "macro", "config_hash",
                 "macro_kept_share", "macro_llm_decisions", "macro_fallbacks", "served_bit_share",
                 "trajectory_rejected_share", "trajectory_masked_share",
                 # issue 22: failure causes, the upper bound and its gap, tasks given up (empty when the
                 # offloading stage does not report them), and the overflow rule the cell ran with
                 "failed_dropped", "failed_no_link", "dropped_bs_mb", "dropped_uav_mb", "bound_success_rate",
                 "bound_served_bit_share", "gap_success_to_bound", "gap_served_to_bound", "bound_exact_share",
                 "given_up", "given_up_share", "overflow", "guided_success_rate", "guided_served_bit_share",
                 "guard_uniform_share", "trajectory_guard_share")
PER_SLOT_COLUMNS = ("method", "load_mb", "seed", "slot", "coverage_metric", "covered_vehicles", "altitude_sum_m",
                    "e_flight_j", "success_rate", "mean_delay_s", "objective", "tasks")
STRING_COLUMNS = ("method", "trajectory", "resources", "offload", "macro", "config_hash", "overflow")
METRICS = ("success_rate", "mean_delay_s", "objective", "coverage_metric", "weighted_energy",
           "energy_flight_j", "energy_compute_j", "energy_comm_j", "local_share", "uav_share", "bs_share",
           "bs_over_capacity_mb", "failed_late_local", "mean_t_local_s", "mean_t_uav_s", "mean_t_bs_s",
           "macro_kept", "macro_calls", "macro_kept_share", "macro_llm_decisions", "macro_fallbacks", "served_bit_share",
           "trajectory_rejected_share", "trajectory_masked_share", "failed_late_uav", "failed_late_bs",
           "failed_dropped", "failed_no_link", "dropped_bs_mb", "dropped_uav_mb", "bound_success_rate",
           "bound_served_bit_share", "gap_success_to_bound", "gap_served_to_bound", "bound_exact_share",
           "given_up", "given_up_share", "guided_success_rate", "guided_served_bit_share", "guard_uniform_share",
           "trajectory_guard_share")


def aggregate(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """{method: {load: {metric: {mean, std, n}}}}; std is the sample std over seeds (0 for one seed)."""
    out: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["method"], float(r["load_mb"])), []).append(r)
    for (m, load), rs in groups.items():
        d = out.setdefault(m, {}).setdefault(fmt_load(load), {})
        for k in METRICS:
            if not all(k in r and r[k] is not None and r[k] != "" for r in rs):
                continue        # absent (older runs) or not measured (no bound, no given_up)
            v = np.array([float(r[k]) for r in rs])
            d[k] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0, "n": int(v.size)}
    return out


def _mean(agg: dict, method: str, load: float, metric: str) -> float | None:
    try:
        return agg[method][fmt_load(load)][metric]["mean"]
    except KeyError:
        return None


def _overall(rows: list[dict[str, Any]], method: str, metric: str) -> float | None:
    v = [float(r[metric]) for r in rows if r["method"] == method]
    return float(np.mean(v)) if v else None


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(float(round(v, 10)) + 0.0)
    return str(v)


def write_csv(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_fmt(r[c]) for c in columns])
    path.write_text(buf.getvalue())


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """results.csv back as dicts (numbers parsed)."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            d: dict[str, Any] = {}
            for k, v in r.items():
                if k in STRING_COLUMNS:
                    d[k] = v
                    continue
                if v == "":
                    d[k] = None         # not measured in that run (e.g. given_up without the stage's counts)
                    continue
                try:
                    d[k] = int(v) if k in ("seed", "slot", "tasks", "slots", "vehicles", "uavs", "given_up") else float(v)
                except ValueError:
                    d[k] = v
            rows.append(d)
    return rows


@dataclass
class EvalResult:
    out_dir: Path
    rows: list[dict[str, Any]]
    per_slot: list[dict[str, Any]]
    views: list[dict[str, Any]]
    checks: list[dict[str, Any]]
    figures: list[Path]
    wall_s: float
    timings: dict[str, float]
    retried: dict[str, int] = field(default_factory=dict)   # task key → attempts (> 1)

