"""``edgesched eval``: the paper's comparison (§V) on held-out generated traces.

For every load L and evaluation seed s a trace is generated (``edgesched.io.generate``,
generator seed s = ``eval.seed_base`` + k, k = 0 … N−1; training uses seeds 100 … 999 and
the held-out replay traces are seeds 1 and 2, so the three sets are disjoint), then every
method replays it in-process through the one pipeline (``run_replay``).  A cell is one
(method, load, seed); cells are independent and deterministic, so they may run in worker
processes (``--jobs``) and the outputs are identical whatever the number of workers.

The methods are in ``eval.methods``, the tables in ``eval.results``, the paper's findings
in ``eval.checks``, the figures in ``eval.plots`` and the report in ``eval.report``.

Outputs in the output directory (all but ``timings.json`` and the report's wall time are
byte-identical for the same arguments):

    results.csv      one row per method × load × seed (``CSV_COLUMNS`` first)
    per_slot.csv     one row per method × load × seed × slot (R_t, success, delay, objective)
    summary.json     means / stds per method × load and the paper's checks
    *.png            the figures (``edgesched.eval.plots``)
    alloc_*.json     the single-slot allocation views' data
    report.md        with ``--report``
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from edgesched.apps.replay import run_replay
from edgesched.core.config import Config, config_hash
from edgesched.core.contracts import StageChoice
from edgesched.core.types import SlotInput
from edgesched.eval import plots
from edgesched.eval.checks import paper_checks
from edgesched.eval.methods import EvalError, eval_seeds, fmt_load, parse_loads
from edgesched.eval.report import write_report
from edgesched.eval.results import (
    CSV_COLUMNS,
    EXTRA_COLUMNS,
    PER_SLOT_COLUMNS,
    EvalResult,
    aggregate,
    read_csv,
    write_csv,
)
from edgesched.io.generate import generate_trace
from edgesched.io.trace import iter_slots
from edgesched.macro.llm.engine import LLM_THREADS_ENV
from edgesched.pipeline import Pipeline


# ====================================================================== cells
@dataclass(frozen=True)
class Cell:
    method: str
    choice: StageChoice
    load_mb: float
    seed: int

    @property
    def key(self) -> str:
        return f"{self.method}/load{fmt_load(self.load_mb)}_seed{self.seed}"


def trace_path(artifacts: Path, load: float, seed: int, slots: int) -> Path:
    return artifacts / "traces" / f"load{fmt_load(load)}_seed{seed}_slots{slots}.mcap"


def ensure_trace(path: Path, cfg: Config, slots: int, load: float, seed: int) -> Path:
    """Generate the evaluation trace (a pure function of its arguments) unless present."""

    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        generate_trace(tmp, cfg, slots=slots, vehicles=cfg.fleet.n_vehicles, uavs=cfg.fleet.n_uavs,
                       loads=[load], seed=seed, progress=False)
        tmp.replace(path)
    return path


def stage_options(seed: int) -> dict[str, dict[str, Any]]:
    """Inference only: no online learning, the LLM in replay mode (no wall budget)."""
    return {"resources": {"learn": False, "seed": seed}, "macro": {"mode": "replay"}}


def summary_row(method: str, choice: StageChoice, load: float, seed: int, s: dict[str, Any], cfg: Config) -> dict[str, Any]:
    e = s["energy_j"]
    w = cfg.weights
    return {
        "method": method, "load_mb": float(load), "seed": int(seed),
        "success_rate": s["success_rate"], "mean_delay_s": s["mean_delay_s"],
        "energy_flight_j": e["flight"], "energy_compute_j": e["compute"], "energy_comm_j": e["comm"],
        "objective": s["objective"], "coverage_metric": s["coverage_metric"],
        "weighted_energy": w.energy_fig_flight * e["flight"] + w.energy_fig_compute * e["compute"] + w.energy_fig_comm * e["comm"],
        "tasks": s["tasks"], "slots": s["slots"], "mean_normalized_delay": s["mean_normalized_delay"],
        "objective_without_macro": s["objective_without_macro"], "covered_vehicles": s["covered_vehicles"],
        "double_covered": s["double_covered"], "trajectory_fallbacks": s["trajectory_fallbacks"],
        "macro_calls": s["macro_calls"], "macro_kept": s["macro_kept"],
        "checker_accepted": s["checker"]["accepted"], "checker_rejected": s["checker"]["rejected"],
        "input_errors": s["input_errors"], **choice.as_dict(), "config_hash": config_hash(cfg),
    }


def run_cell(cell: Cell, trace: Path, cfg: Config, artifacts: Path | None) -> dict[str, Any]:
    """Replay one trace with one method; returns {row, per_slot, wall_s}."""

    per_slot: list[dict[str, Any]] = []
    diag = Diagnostics(cfg)

    def on_slot(res: Any) -> None:
        m = res.metrics
        diag.add(res)
        per_slot.append({"method": cell.method, "load_mb": cell.load_mb, "seed": cell.seed, "slot": m["slot"],
                         "coverage_metric": m["coverage_metric"], "covered_vehicles": m["covered_vehicles"],
                         "altitude_sum_m": float(np.sum(res.uav_pos[:, 2])), "e_flight_j": m["energy_j"]["flight"],
                         "success_rate": m["success_rate"], "mean_delay_s": m["mean_delay_s"],
                         "objective": m["objective"], "tasks": m["tasks"]})

    out = summ = None
    if artifacts is not None:
        base = artifacts / "runs" / cell.method
        base.mkdir(parents=True, exist_ok=True)
        stem = f"load{fmt_load(cell.load_mb)}_seed{cell.seed}"
        out, summ = base / f"{stem}.mcap", base / f"{stem}.summary.json"
    t0 = time.perf_counter()
    s = run_replay(trace, cfg, cell.choice, seed=cell.seed, out=out, summary_json=summ, on_slot=on_slot,
                   stage_options=stage_options(cell.seed))
    row = summary_row(cell.method, cell.choice, cell.load_mb, cell.seed, s, cfg)
    row.update(diag.result())
    return {"key": cell.key, "row": row, "per_slot": per_slot, "wall_s": time.perf_counter() - t0}


class Diagnostics:
    """Where the load went and why tasks failed, over the slots of a cell (explains the
    LP-vs-MADDPG comparison): shares of the load computed locally / at UAVs / at the BS,
    the BS load per slot and how much of it exceeds the BS capacity f_I Δt / c, and, of the
    failed tasks, the share whose local / UAV / BS branch missed the deadline."""

    def __init__(self, cfg: Config) -> None:
        cp = cfg.compute
        self.cap_bs = cp.f_bs_hz * cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
        self.load = np.zeros(3)
        self.total = 0.0
        self.bs_over = 0.0
        self.late = np.zeros(3)
        self.failed = 0
        self.slots = 0
        self.t_sum = np.zeros(3)       # branch completion times summed over the tasks that use the branch
        self.t_n = np.zeros(3)

    def add(self, res: Any) -> None:
        fin = res.final
        size = fin.problem.bits * 1e-6
        g, out = fin.solution.gamma, fin.outcome
        part = (g * size[:, None]).sum(axis=0)
        self.load += part
        self.total += float(size.sum())
        self.bs_over += max(0.0, float(part[2]) - self.cap_bs)
        bad = out.active & ~out.success
        tmax = fin.problem.deadline_s
        self.late += [float((bad & (out.t_local > tmax)).sum()), float((bad & (out.t_uav > tmax)).sum()),
                      float((bad & (out.t_bs > tmax)).sum())]
        self.failed += int(bad.sum())
        self.slots += 1
        for k, t in enumerate((out.t_local, out.t_uav, out.t_bs)):
            use = out.active & (g[:, k] > 0) & np.isfinite(t)
            self.t_sum[k] += float(t[use].sum())
            self.t_n[k] += float(use.sum())

    def result(self) -> dict[str, float]:
        sh = self.load / self.total if self.total > 0 else np.zeros(3)
        lt = self.late / self.failed if self.failed else np.zeros(3)
        n = max(1, self.slots)
        tb = np.divide(self.t_sum, self.t_n, out=np.zeros(3), where=self.t_n > 0)
        return {"local_share": float(sh[0]), "uav_share": float(sh[1]), "bs_share": float(sh[2]),
                "mean_t_local_s": float(tb[0]), "mean_t_uav_s": float(tb[1]), "mean_t_bs_s": float(tb[2]),
                "bs_load_mb": float(self.load[2] / n), "bs_over_capacity_mb": self.bs_over / n,
                "failed_late_local": float(lt[0]), "failed_late_uav": float(lt[1]), "failed_late_bs": float(lt[2])}


# ====================================================================== allocation views
def allocation_view(cfg: Config, choice: StageChoice, method: str, trace: Path, slot: int, omega2: float,
                    max_vehicles: int, seed: int) -> dict[str, Any]:
    """One slot's allocation (paper Figs. AoIOver / DistOver) with ω2 = ``omega2``: per
    vehicle ratios γ and branch completion times, and the load on the BS, each UAV and the
    vehicles (local), with the nodes' per-slot capacities."""

    c2 = dataclasses.replace(cfg, weights=dataclasses.replace(cfg.weights, omega2=float(omega2)))
    pipe = Pipeline(c2, choice, seed=seed, stage_options=stage_options(seed))
    res = inp = None
    for item in iter_slots(str(trace), c2):
        if not isinstance(item, SlotInput):
            continue
        res, inp = pipe.run_slot(item), item
        if item.slot >= slot:
            break
    if res is None or inp is None:
        raise EvalError(f"allocation view: trace {trace} holds no slot")
    fin = res.final
    g, out = fin.solution.gamma, fin.outcome
    size = inp.tasks.size_mb
    act = np.flatnonzero(size > 0)[:max_vehicles]
    cp = c2.compute
    cap = cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
    assoc = res.links.assoc
    n_u = len(res.uav_pos)
    uav_load = [float((g[assoc == u, 1] * size[assoc == u]).sum()) for u in range(n_u)]

    def fl(a: Iterable[float]) -> list[float]:
        return [float(round(float(x), 6)) + 0.0 for x in a]

    return {
        "method": method, "stages": choice.as_dict(), "omega2": float(omega2), "slot": int(res.slot),
        "load_mb": float(size.sum()), "trace": trace.name, "config_hash": config_hash(c2),
        "vehicle_ids": [int(inp.vehicles.ids[m]) for m in act],
        "size_mb": fl(size[act]), "uav": [int(assoc[m]) for m in act],
        "gamma_local": fl(g[act, 0]), "gamma_uav": fl(g[act, 1]), "gamma_bs": fl(g[act, 2]),
        "t_local_s": fl(out.t_local[act]), "t_uav_s": fl(np.minimum(out.t_uav[act], 1e3)),
        "t_bs_s": fl(np.minimum(out.t_bs[act], 1e3)), "deadline_s": float(cfg.tasks.deadline_s),
        "load_bs_mb": float(round(float((g[:, 2] * size).sum()), 6)),
        "load_uav_mb": fl(uav_load), "load_local_mb": float(round(float((g[:, 0] * size).sum()), 6)),
        "cap_bs_mb": cp.f_bs_hz * cap, "cap_uav_mb": cp.f_uav_hz * cap, "cap_vehicle_mb": cp.f_vehicle_hz * cap,
        "success_rate": res.metrics["success_rate"], "mean_delay_s": res.metrics["mean_delay_s"],
        "energy_j": res.metrics["energy_j"], "objective": res.metrics["objective"],
    }


def pick_alloc_method(cfg: Config, methods: dict[str, StageChoice]) -> str | None:
    """``eval.alloc_method`` if it is run, else the first LP method run (None: no view)."""
    if cfg.eval.alloc_method in methods:
        return cfg.eval.alloc_method
    return next((m for m, ch in methods.items() if ch.offload == "lp"), None)


# ====================================================================== worker
def configure_logs(level: str | None) -> None:
    """Drop stage log lines below ``level`` (the LLM stage logs every call at info)."""
    if level is None:
        return
    import logging

    import structlog

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(getattr(logging, level.upper(), logging.INFO)))


def _work(task: tuple) -> dict[str, Any]:
    kind = task[0]
    if kind == "cell":
        _, cell, trace, cfg, artifacts = task
        return run_cell(cell, trace, cfg, artifacts)
    _, cfg, choice, method, trace, slot, omega2, max_v, seed = task
    t0 = time.perf_counter()
    view = allocation_view(cfg, choice, method, trace, slot, omega2, max_v, seed)
    return {"key": f"alloc/{omega2:g}", "view": view, "wall_s": time.perf_counter() - t0}


def _cost(task: tuple) -> int:
    """Rough relative cost for scheduling: LLM cells first (≈ 1 s per slot)."""
    if task[0] == "cell":
        return 100 if task[1].choice.macro == "llm" else 1
    return 50


# ====================================================================== the run
def run_eval(cfg: Config, methods: dict[str, StageChoice], loads: Sequence[float], n_seeds: int, out_dir: str | Path,
             slots: int = 100, jobs: int = 1, artifacts: str | Path | None = None, alloc_views: bool = True,
             report: bool = False, command: str = "", progress: Callable[[int], Any] | None = None,
             on_done: Callable[[str, float], None] | None = None, log_level: str | None = None) -> EvalResult:
    """Run every cell, write the CSVs, the figures and (``report``) ``report.md``.

    ``progress(total)`` is called once with the number of tasks; ``on_done(key, wall_s)``
    after each one (in completion order)."""
    t_start = time.perf_counter()
    if slots < 1:
        raise EvalError("--slots must be >= 1")
    if jobs < 1:
        raise EvalError("--jobs must be >= 1")
    loads = parse_loads(loads)
    seeds = eval_seeds(cfg, n_seeds)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    art = Path(artifacts) if artifacts else out_dir / "artifacts"

    tasks: list[tuple] = []
    for L in loads:
        for s in seeds:
            tr = ensure_trace(trace_path(art, L, s, slots), cfg, slots, L, s)
            for m, ch in methods.items():
                tasks.append(("cell", Cell(m, ch, L, s), tr, cfg, art))
    view_method = pick_alloc_method(cfg, methods) if alloc_views else None
    if view_method:
        vs = int(cfg.eval.alloc_slot)
        vtr = ensure_trace(trace_path(art, cfg.eval.alloc_load_mb, seeds[0], vs + 1), cfg, vs + 1,
                           cfg.eval.alloc_load_mb, seeds[0])
        for w2 in cfg.eval.alloc_omega2:
            tasks.append(("view", cfg, methods[view_method], view_method, vtr, vs, float(w2),
                          int(cfg.eval.alloc_max_vehicles), seeds[0]))
    if progress:
        progress(len(tasks))

    results: dict[str, dict[str, Any]] = {}
    order = sorted(range(len(tasks)), key=lambda i: (-_cost(tasks[i]), i))
    configure_logs(log_level)
    if jobs == 1:
        for i in order:
            r = _work(tasks[i])
            results[r["key"]] = r
            if on_done:
                on_done(r["key"], r["wall_s"])
    else:
        # each worker's llama.cpp gets its share of the cores: spinning threads on an
        # oversubscribed CPU slow every one of them down many times (decisions do not
        # depend on the thread count: tests/test_llm_model.py)
        os.environ[LLM_THREADS_ENV] = str(max(1, (os.cpu_count() or 2) // jobs))
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=configure_logs,
                                    initargs=(log_level,)) as pool:
            futs = [pool.submit(_work, tasks[i]) for i in order]
            for f in cf.as_completed(futs):
                r = f.result()
                results[r["key"]] = r
                if on_done:
                    on_done(r["key"], r["wall_s"])

    cells = [t[1] for t in tasks if t[0] == "cell"]
    rank = {m: i for i, m in enumerate(methods)}
    cells.sort(key=lambda c: (rank[c.method], c.load_mb, c.seed))
    rows = [results[c.key]["row"] for c in cells]
    per_slot = [p for c in cells for p in results[c.key]["per_slot"]]
    views = [results[f"alloc/{float(w):g}"]["view"] for w in cfg.eval.alloc_omega2] if view_method else []

    write_csv(out_dir / "results.csv", rows, CSV_COLUMNS + EXTRA_COLUMNS)
    write_csv(out_dir / "per_slot.csv", per_slot, PER_SLOT_COLUMNS)
    for v in views:
        (out_dir / f"alloc_omega2_{v['omega2']:g}.json").write_text(json.dumps(v, indent=1, sort_keys=True) + "\n")
    wall = time.perf_counter() - t_start
    timings = {k: round(v["wall_s"], 3) for k, v in sorted(results.items())}
    (out_dir / "timings.json").write_text(json.dumps({"wall_s": round(wall, 3), "jobs": jobs, "command": command,
                                                      "tasks": timings}, indent=1, sort_keys=True) + "\n")
    return finish(cfg, out_dir, rows, per_slot, views, methods, loads, seeds, slots, wall, timings, report, command)


def finish(cfg: Config, out_dir: Path, rows: list[dict[str, Any]], per_slot: list[dict[str, Any]],
           views: list[dict[str, Any]], methods: dict[str, StageChoice], loads: list[float], seeds: list[int],
           slots: int, wall: float, timings: dict[str, float], report: bool, command: str) -> EvalResult:
    """Checks, summary.json, figures and (``report``) report.md from the cells' results."""
    checks = paper_checks(rows, methods, loads, per_slot, cfg.weights.omega_e, views,
                          sensing=(cfg.uav.sensing_range_m, cfg.uav.theta_max_deg))
    summary = {"methods": {m: ch.as_dict() for m, ch in methods.items()}, "method_order": list(methods),
               "loads_mb": loads, "seeds": seeds, "slots": slots, "config_hash": config_hash(cfg),
               "aggregate": aggregate(rows), "checks": checks}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    figures = plots.eval_figures(out_dir, rows, per_slot, views, methods, loads, cfg)
    res = EvalResult(out_dir, rows, per_slot, views, checks, figures, wall, timings)
    if report:
        write_report(res, methods, loads, seeds, slots, cfg, command)
    return res


def replot(cfg: Config, out_dir: str | Path, report: bool = True) -> EvalResult:
    """Redraw the figures, checks and report of a finished run from its files (no replay)."""
    out_dir = Path(out_dir)
    try:
        summ = json.loads((out_dir / "summary.json").read_text())
        tim = json.loads((out_dir / "timings.json").read_text())
        rows = read_csv(out_dir / "results.csv")
        per_slot = read_csv(out_dir / "per_slot.csv")
    except (OSError, ValueError) as exc:
        raise EvalError(f"--replot: {out_dir} holds no finished evaluation: {exc}") from exc
    order = summ.get("method_order") or list(dict.fromkeys(r["method"] for r in rows))
    methods = {m: StageChoice(**summ["methods"][m]) for m in order}
    views = [json.loads((out_dir / f"alloc_omega2_{float(w):g}.json").read_text()) for w in cfg.eval.alloc_omega2
             if (out_dir / f"alloc_omega2_{float(w):g}.json").is_file()]
    return finish(cfg, out_dir, rows, per_slot, views, methods, [float(x) for x in summ["loads_mb"]],
                  [int(x) for x in summ["seeds"]], int(summ["slots"]), float(tim["wall_s"]), tim["tasks"], report,
                  tim.get("command", ""))
