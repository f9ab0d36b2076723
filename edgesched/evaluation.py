"""``edgesched eval``: the paper's comparison (§V) on held-out generated traces.

For every load L and evaluation seed s a trace is generated (``edgesched.io.generate``,
generator seed s = ``eval.seed_base`` + k, k = 0 … N−1; training uses seeds 100 … 999 and
the held-out replay traces are seeds 1 and 2, so the three sets are disjoint), then every
method replays it in-process through the one pipeline (``run_replay``).  A cell is one
(method, load, seed); cells are independent and deterministic, so they may run in worker
processes (``--jobs``) and the outputs are identical whatever the number of workers.

Methods (ids are an interface) — trajectory + resources + macro + offload:

    proposed         socp            + ddpg + llm       + lp       (paper: Proposed)
    drl-resource     socp            + ddpg + none      + lp       (paper: DRL-Resource, no LLM)
    madqn-traj       madqn           + ddpg + none      + lp       (paper: MADQN-Traj)
    full-madrl       madqn           + ddpg + none      + maddpg   (paper: Full-MADRL)
    maddpg-task      socp            + ddpg + none      + maddpg   (paper: MADDPG-Task)
    heuristic-macro  socp            + ddpg + heuristic + lp       (ours: rule-based macro stage)
    socp-fixed-alt   socp-fixed-alt  + ddpg + none      + lp       (ours: paper's fixed-altitude SOCP)
    madqn-fixed-alt  madqn-fixed-alt + ddpg + none      + lp       (ours: the fixed-altitude MADQN)

The paper's LVM-Traj needs a large vision model that cannot run here; it is left out.
A custom combination can be given as ``trajectory+resources+offload+macro`` (its id is that
string), e.g. ``hover+static+lp+none``.

Outputs in the output directory (all but ``timings.json`` and the report's wall time are
byte-identical for the same arguments):

    results.csv      one row per method × load × seed (``CSV_COLUMNS`` first)
    per_slot.csv     one row per method × load × seed × slot (R_t, success, delay, objective)
    summary.json     means / stds per method × load and the paper's checks
    *.png            the figures (``edgesched.plots.eval``)
    alloc_*.json     the single-slot allocation views' data
    report.md        with ``--report``
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import io
import json
import math
import multiprocessing as mp
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .config import Config, config_hash
from .pipeline import StageChoice

METHODS: dict[str, StageChoice] = {
    "proposed": StageChoice(trajectory="socp", resources="ddpg", offload="lp", macro="llm"),
    "drl-resource": StageChoice(trajectory="socp", resources="ddpg", offload="lp", macro="none"),
    "madqn-traj": StageChoice(trajectory="madqn", resources="ddpg", offload="lp", macro="none"),
    "full-madrl": StageChoice(trajectory="madqn", resources="ddpg", offload="maddpg", macro="none"),
    "maddpg-task": StageChoice(trajectory="socp", resources="ddpg", offload="maddpg", macro="none"),
    "heuristic-macro": StageChoice(trajectory="socp", resources="ddpg", offload="lp", macro="heuristic"),
    "socp-fixed-alt": StageChoice(trajectory="socp-fixed-alt", resources="ddpg", offload="lp", macro="none"),
    "madqn-fixed-alt": StageChoice(trajectory="madqn-fixed-alt", resources="ddpg", offload="lp", macro="none"),
}
LABELS = {
    "proposed": "Proposed", "drl-resource": "DRL-Resource (no LLM)", "madqn-traj": "MADQN-Traj",
    "full-madrl": "Full-MADRL", "maddpg-task": "MADDPG-Task", "heuristic-macro": "Heuristic-Macro (ours)",
    "socp-fixed-alt": "SOCP fixed alt. (ours)", "madqn-fixed-alt": "MADQN fixed alt. (ours)",
}
PAPER_METHODS = ("proposed", "drl-resource", "madqn-traj", "full-madrl", "maddpg-task")
DEFAULT_METHODS = tuple(METHODS)
DEFAULT_LOADS = (30.0, 35.0, 40.0, 45.0, 50.0)

CSV_COLUMNS = ("method", "load_mb", "seed", "success_rate", "mean_delay_s", "energy_flight_j", "energy_compute_j",
               "energy_comm_j", "objective", "coverage_metric")
EXTRA_COLUMNS = ("weighted_energy", "tasks", "slots", "mean_normalized_delay", "objective_without_macro",
                 "covered_vehicles", "double_covered", "trajectory_fallbacks", "macro_calls", "macro_kept",
                 "checker_accepted", "checker_rejected", "input_errors", "local_share", "uav_share", "bs_share",
                 "bs_load_mb", "bs_over_capacity_mb", "failed_late_local", "failed_late_uav", "failed_late_bs",
                 "mean_t_local_s", "mean_t_uav_s", "mean_t_bs_s", "trajectory", "resources", "offload", "macro", "config_hash")
PER_SLOT_COLUMNS = ("method", "load_mb", "seed", "slot", "coverage_metric", "covered_vehicles", "altitude_sum_m",
                    "e_flight_j", "success_rate", "mean_delay_s", "objective", "tasks")
STRING_COLUMNS = ("method", "trajectory", "resources", "offload", "macro", "config_hash")
METRICS = ("success_rate", "mean_delay_s", "objective", "coverage_metric", "weighted_energy",
           "energy_flight_j", "energy_compute_j", "energy_comm_j", "local_share", "uav_share", "bs_share",
           "bs_over_capacity_mb", "failed_late_local", "mean_t_local_s", "mean_t_uav_s", "mean_t_bs_s",
           "macro_kept", "macro_calls")


class EvalError(ValueError):
    """Bad evaluation arguments (unknown method, empty load list …)."""


# ====================================================================== arguments
def parse_methods(text: str | Sequence[str]) -> dict[str, StageChoice]:
    """Method ids (or ``traj+res+offload+macro`` combinations) → stage choices, in order."""
    from . import stages

    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text) if t.strip()]
    if not items:
        raise EvalError("--methods: no method given")
    out: dict[str, StageChoice] = {}
    for it in items:
        if it in METHODS:
            out[it] = METHODS[it]
            continue
        parts = it.split("+")
        if len(parts) != 4:
            raise EvalError(f"--methods: unknown method {it!r}; choose from {', '.join(METHODS)} "
                            f"or give trajectory+resources+offload+macro")
        ch = StageChoice(*parts)
        for kind, reg in (("trajectory", stages.TRAJECTORY), ("resources", stages.RESOURCES),
                          ("offload", stages.OFFLOAD), ("macro", stages.MACRO)):
            if getattr(ch, kind) not in reg:
                raise EvalError(f"--methods {it!r}: unknown {kind} stage {getattr(ch, kind)!r}")
        out[it] = ch
    return out


def parse_loads(text: str | Sequence[float]) -> list[float]:
    try:
        loads = [float(x) for x in (text.split(",") if isinstance(text, str) else text) if str(x).strip()]
    except ValueError as exc:
        raise EvalError(f"--loads: {exc}") from exc
    if not loads or any(not math.isfinite(x) or x < 0 for x in loads):
        raise EvalError("--loads: give one or more loads in Mb, e.g. 30,35,40")
    return sorted(dict.fromkeys(loads))


def eval_seeds(cfg: Config, n: int) -> list[int]:
    """The generator seeds of the evaluation traces: seed_base … seed_base + n − 1."""
    if n < 1:
        raise EvalError("--seeds must be >= 1")
    base = int(cfg.eval.seed_base)
    if base < 1000:
        raise EvalError(f"eval.seed_base {base} overlaps the training seeds (100 … 999) or the held-out traces (1, 2)")
    return [base + k for k in range(n)]


def label(method: str) -> str:
    return LABELS.get(method, method)


def fmt_load(load: float) -> str:
    return f"{load:g}"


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
    from .io.generate import generate_trace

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
    from .replay import run_replay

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
    from .io.trace import iter_slots
    from .pipeline import Pipeline
    from .types import SlotInput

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


# ====================================================================== statistics and checks
def aggregate(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """{method: {load: {metric: {mean, std, n}}}}; std is the sample std over seeds (0 for one seed)."""
    out: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["method"], float(r["load_mb"])), []).append(r)
    for (m, load), rs in groups.items():
        d = out.setdefault(m, {}).setdefault(fmt_load(load), {})
        for k in METRICS:
            if not all(k in r for r in rs):
                continue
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


def _method_with_trajectory(methods: dict[str, StageChoice], traj: str) -> str | None:
    return next((m for m, ch in methods.items() if ch.trajectory == traj), None)


def break_even_omega_h(per_slot: list[dict[str, Any]], a: str, b: str, cfg_omega_e: float) -> float | None:
    """ω_h at which methods ``a`` and ``b`` (policies fixed) have the same mean R_t:
    R_t = covered − ω_h Σh − ω_e E_flight, so ω_h* = (Δcovered − ω_e ΔE) / ΔΣh (None if ΔΣh = 0)."""
    def means(m: str) -> tuple[float, float, float] | None:
        ps = [p for p in per_slot if p["method"] == m]
        if not ps:
            return None
        return tuple(float(np.mean([float(p[k]) for p in ps])) for k in ("covered_vehicles", "altitude_sum_m", "e_flight_j"))
    ma, mb = means(a), means(b)
    if ma is None or mb is None or abs(ma[1] - mb[1]) < 1e-9:
        return None
    return (ma[0] - mb[0] - cfg_omega_e * (ma[2] - mb[2])) / (ma[1] - mb[1])


def paper_checks(rows: list[dict[str, Any]], methods: dict[str, StageChoice], loads: list[float],
                 per_slot: list[dict[str, Any]] | None = None, omega_e: float = 0.0,
                 views: list[dict[str, Any]] | None = None,
                 sensing: tuple[float, float] | None = None) -> list[dict[str, Any]]:
    """The paper's qualitative findings (§V) as checks: {name, status (pass/fail/n/a), detail}."""
    agg = aggregate(rows)
    checks: list[dict[str, Any]] = []
    lo, hi = min(loads), max(loads)

    # 1. success falls with load for every method
    if len(loads) >= 2:
        parts, ok = [], True
        for m in methods:
            a, b = _mean(agg, m, lo, "success_rate"), _mean(agg, m, hi, "success_rate")
            seq = [_mean(agg, m, L, "success_rate") for L in loads]
            ups = sum(1 for x, y in zip(seq, seq[1:]) if y > x + 1e-12)
            ok &= b < a
            parts.append(f"{m}: {a:.3f} → {b:.3f} ({ups} rise(s) between neighbouring loads)")
        checks.append({"name": f"success rate falls with load ({fmt_load(lo)} → {fmt_load(hi)} Mb) for every method",
                       "status": "pass" if ok else "fail", "detail": "; ".join(parts)})

    # 2. LP offloading beats MADDPG offloading in delay and success
    pairs = [(a, b) for b, cb in methods.items() if cb.offload == "maddpg"
             for a, ca in methods.items() if ca == dataclasses.replace(cb, offload="lp")]
    if pairs:
        parts, ok = [], True
        for a, b in pairs:
            for L in loads:
                da, db = _mean(agg, a, L, "mean_delay_s"), _mean(agg, b, L, "mean_delay_s")
                sa, sb = _mean(agg, a, L, "success_rate"), _mean(agg, b, L, "success_rate")
                ok &= (da < db) and (sa > sb)
                parts.append(f"{fmt_load(L)} Mb {a} vs {b}: delay {da:.3f} vs {db:.3f} s, success {sa:.3f} vs {sb:.3f}")
        why = ""
        a, b = pairs[0]
        keys = ("local_share", "bs_share", "bs_over_capacity_mb", "failed_late_local", "mean_t_local_s", "mean_t_bs_s")
        if all(_mean(agg, a, hi, k) is not None for k in keys):
            va = {k: _mean(agg, a, hi, k) for k in keys}
            vb = {k: _mean(agg, b, hi, k) for k in keys}
            why = (f"At {fmt_load(hi)} Mb the LP ({a}) keeps the BS within its capacity (eqs. 25–26; "
                   f"{va['bs_share']:.1%} of the load, {va['bs_over_capacity_mb']:.2f} Mb/slot over) and leaves "
                   f"{va['local_share']:.1%} to the 0.5 GHz vehicle CPUs: local parts finish after "
                   f"{va['mean_t_local_s']:.2f} s on average, BS parts after {va['mean_t_bs_s']:.2f} s.  MADDPG ({b}) "
                   f"ignores the capacities as in the paper ({vb['bs_share']:.1%} at the BS, "
                   f"{vb['bs_over_capacity_mb']:.2f} Mb/slot over), but in the FIFO execution the excess is only "
                   f"queued, not lost: BS parts finish after {vb['mean_t_bs_s']:.2f} s, local parts after "
                   f"{vb['mean_t_local_s']:.2f} s ({vb['local_share']:.1%} local), so T_m = max of the branches is "
                   f"shorter.  Late local parts cause {va['failed_late_local']:.1%} (LP) and "
                   f"{vb['failed_late_local']:.1%} (MADDPG) of the failures.")
        checks.append({"name": "LP offloading beats MADDPG offloading in delay and success (every load)",
                       "status": "pass" if ok else "fail", "detail": "; ".join(parts), "why": why})
        if len(loads) >= 2:
            parts, ok = [], True
            for a, b in pairs:
                da = _mean(agg, a, lo, "success_rate") - _mean(agg, a, hi, "success_rate")
                db = _mean(agg, b, lo, "success_rate") - _mean(agg, b, hi, "success_rate")
                ok &= db > da
                parts.append(f"{b} falls by {db:.3f}, {a} by {da:.3f}")
            checks.append({"name": f"MADDPG's success rate falls faster with load than LP's ({fmt_load(lo)} → "
                                   f"{fmt_load(hi)} Mb)", "status": "pass" if ok else "fail", "detail": "; ".join(parts)})
    else:
        checks.append({"name": "LP offloading beats MADDPG offloading in delay and success", "status": "n/a",
                       "detail": "needs a maddpg method and the same stages with lp (drl-resource & maddpg-task, "
                                 "madqn-traj & full-madrl)"})

    # 3. socp beats madqn on R_t; the gap narrows at fixed altitude
    ms, mq = _method_with_trajectory(methods, "socp"), _method_with_trajectory(methods, "madqn")
    if ms and mq:
        rs, rq = _overall(rows, ms, "coverage_metric"), _overall(rows, mq, "coverage_metric")
        gap = rs - rq
        detail = f"mean R_t socp {rs:.3f} vs madqn {rq:.3f} (gap {gap:+.3f})"
        if per_slot:
            cs = {m: [p for p in per_slot if p["method"] == m] for m in (ms, mq)}
            cov = {m: float(np.mean([float(p["covered_vehicles"]) for p in v])) for m, v in cs.items()}
            alt = {m: float(np.mean([float(p["altitude_sum_m"]) for p in v])) for m, v in cs.items()}
            detail += (f"; covered vehicles {cov[ms]:.1f} vs {cov[mq]:.1f}, Σ altitude {alt[ms]:.0f} vs {alt[mq]:.0f} m")
            be = break_even_omega_h(per_slot, mq, ms, omega_e)
            if be is not None:
                detail += f"; the two R_t are equal at ω_h = {be:.4f} /m (policies fixed)"
        why = ""
        if per_slot:
            why = (f"MADQN is trained on R_t itself and keeps the fleet at Σh = {alt[mq]:.0f} m (SOCP {alt[ms]:.0f} m): "
                   f"with ω_h the altitude costs little against the disc area it buys (R = z tan θ_max).  The SOCP "
                   f"minimises its own objective (eq. local_opt: load-weighted coverage of the vehicles sensed within "
                   f"s_r, altitude and energy terms), not R_t.")
            if sensing is not None:
                s_r, theta = sensing
                z_see = s_r / np.tan(np.radians(theta))
                why += (f"  Its problem holds only the vehicles within s_r = {s_r:g} m, so above z = s_r / tan θ_max = "
                        f"{z_see:.1f} m its disc outgrows what it senses and climbing gains nothing in its objective "
                        f"(benchmarks/trajectory_pipeline.py --set uav.sensing_range_m=… measures the effect).")
        checks.append({"name": "SOCP beats MADQN on R_t", "status": "pass" if gap > 0 else "fail", "detail": detail,
                       "why": why})
        fs, fq = _method_with_trajectory(methods, "socp-fixed-alt"), _method_with_trajectory(methods, "madqn-fixed-alt")
        if fs and fq:
            rfs, rfq = _overall(rows, fs, "coverage_metric"), _overall(rows, fq, "coverage_metric")
            gf = rfs - rfq
            checks.append({"name": "the SOCP–MADQN R_t gap narrows at fixed altitude",
                           "status": "pass" if abs(gf) < abs(gap) else "fail",
                           "detail": f"fixed altitude: socp {rfs:.3f} vs madqn {rfq:.3f} (gap {gf:+.3f}) "
                                     f"vs variable altitude gap {gap:+.3f} (|gap| compared)"})
        else:
            checks.append({"name": "the SOCP–MADQN R_t gap narrows at fixed altitude", "status": "n/a",
                           "detail": "needs socp-fixed-alt and madqn-fixed-alt"})
    else:
        checks.append({"name": "SOCP beats MADQN on R_t", "status": "n/a", "detail": "needs a socp and a madqn method"})

    # 4. Proposed has the highest success rate at 45–50 Mb
    high = [L for L in loads if L >= 45.0]
    if "proposed" in methods and len(methods) > 1 and high:
        parts, ok = [], True
        for L in high:
            p = _mean(agg, "proposed", L, "success_rate")
            best_other = max((_mean(agg, m, L, "success_rate"), m) for m in methods if m != "proposed")
            ok &= p >= best_other[0]
            parts.append(f"{fmt_load(L)} Mb: proposed {p:.4f}, best other {best_other[1]} {best_other[0]:.4f}")
        calls = sum(float(r.get("macro_calls", 0)) for r in rows if r["method"] == "proposed")
        kept = sum(float(r.get("macro_kept", 0)) for r in rows if r["method"] == "proposed")
        slots_run = sum(float(r.get("slots", 0)) for r in rows if r["method"] == "proposed")
        why = (f"The LLM was called in {calls:.0f} of {slots_run:.0f} slots and its adjusted allocation was kept "
               f"(lower executed objective than without it) in {kept:.0f}.")
        if "drl-resource" in methods:
            diffs = [(_mean(agg, "proposed", L, "success_rate") or 0) - (_mean(agg, "drl-resource", L, "success_rate") or 0)
                     for L in loads]
            why += f"  Proposed − DRL-Resource success: {', '.join(f'{d:+.4f}' for d in diffs)} over the loads."
        checks.append({"name": "Proposed has the highest success rate at 45–50 Mb", "status": "pass" if ok else "fail",
                       "detail": "; ".join(parts), "why": why})
    else:
        checks.append({"name": "Proposed has the highest success rate at 45–50 Mb", "status": "n/a",
                       "detail": "needs proposed, another method and a load >= 45 Mb"})

    # 5. single-slot views (Figs. AoIOver / DistOver): delay emphasis fills the BS, energy
    #    emphasis moves load from the BS to the UAVs
    if views and len(views) >= 2:
        lo_w, hi_w = min(views, key=lambda v: v["omega2"]), max(views, key=lambda v: v["omega2"])
        bs_lo, bs_hi = lo_w["load_bs_mb"], hi_w["load_bs_mb"]
        u_lo, u_hi = sum(lo_w["load_uav_mb"]), sum(hi_w["load_uav_mb"])
        ok = bs_hi < bs_lo and u_hi > u_lo
        checks.append({"name": f"energy emphasis (ω2 = {hi_w['omega2']:g}) moves load from the BS to the UAVs "
                               f"(vs ω2 = {lo_w['omega2']:g}, one slot at {lo_w['load_mb']:g} Mb)",
                       "status": "pass" if ok else "fail",
                       "detail": f"BS {bs_lo:.2f} → {bs_hi:.2f} Mb (capacity {lo_w['cap_bs_mb']:g}), UAVs {u_lo:.2f} → "
                                 f"{u_hi:.2f} Mb, local {lo_w['load_local_mb']:.2f} → {hi_w['load_local_mb']:.2f} Mb"})
    return checks


# ====================================================================== files
def _fmt(v: Any) -> str:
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
                try:
                    d[k] = int(v) if k in ("seed", "slot", "tasks", "slots") else float(v)
                except ValueError:
                    d[k] = v
            rows.append(d)
    return rows


# ====================================================================== the run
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
    from .plots import eval as plots

    checks = paper_checks(rows, methods, loads, per_slot, cfg.weights.omega_e, views,
                          sensing=(cfg.uav.sensing_range_m, cfg.uav.theta_max_deg))
    summary = {"methods": {m: ch.as_dict() for m, ch in methods.items()}, "method_order": list(methods),
               "loads_mb": loads, "seeds": seeds, "slots": slots, "config_hash": config_hash(cfg),
               "aggregate": aggregate(rows), "checks": checks}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    figures = plots.eval_figures(out_dir, rows, per_slot, views, methods, loads, cfg)
    res = EvalResult(out_dir, rows, per_slot, views, checks, figures, wall, timings)
    if report:
        from .eval_report import write_report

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
