"""One cell of ``edgesched eval`` (a method on one generated trace) and one allocation view:
the pure functions every backend runs (``eval.backends``), plus the traces they replay."""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from edgesched.apps.replay import run_replay
from edgesched.apps.summary import task_rates
from edgesched.core.config import Config, config_hash
from edgesched.core.contracts import StageChoice
from edgesched.core.types import SlotInput
from edgesched.eval.bound import guided_rates, slot_bound
from edgesched.eval.methods import EvalError, fmt_load, stage_options  # noqa: F401 - re-exported
from edgesched.io.generate import generate_trace
from edgesched.io.trace import iter_slots
from edgesched.model.queues import EPS_GAMMA
from edgesched.pipeline import Pipeline


# ====================================================================== cells
@dataclass(frozen=True)
class Cell:
    method: str
    choice: StageChoice
    load_mb: float
    seed: int
    vehicles: int = 50
    uavs: int = 5

    @property
    def key(self) -> str:
        return f"{self.method}/{fleet_tag(self.vehicles, self.uavs)}/load{fmt_load(self.load_mb)}_seed{self.seed}"


def fleet_tag(vehicles: int, uavs: int) -> str:
    return f"v{int(vehicles)}_u{int(uavs)}"


def trace_path(artifacts: Path, load: float, seed: int, slots: int, vehicles: int, uavs: int) -> Path:
    return artifacts / "traces" / f"{fleet_tag(vehicles, uavs)}_load{fmt_load(load)}_seed{seed}_slots{slots}.mcap"


def ensure_trace(path: Path, cfg: Config, slots: int, load: float, seed: int, vehicles: int, uavs: int) -> Path:
    """Generate the evaluation trace (a pure function of its arguments) unless present."""

    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp")
        generate_trace(tmp, cfg, slots=slots, vehicles=int(vehicles), uavs=int(uavs), loads=[load], seed=seed,
                       progress=False)
        tmp.replace(path)
    return path


def parse_fleet(text: str | Sequence[int] | None, default: int, what: str, lo: int) -> list[int]:
    """``--vehicles 50,100`` / ``--uavs 5,10`` → sorted distinct sizes (None: the config's)."""
    if text is None or text == "":
        return [int(default)]
    try:
        vals = [int(str(x).strip()) for x in (text.split(",") if isinstance(text, str) else text) if str(x).strip()]
    except ValueError as exc:
        raise EvalError(f"--{what}: {exc}") from exc
    if not vals or any(v < lo for v in vals):
        raise EvalError(f"--{what}: give one or more integers >= {lo}, e.g. 50,100")
    return sorted(dict.fromkeys(vals))


def summary_row(method: str, choice: StageChoice, load: float, seed: int, s: dict[str, Any], cfg: Config,
                vehicles: int = 0, uavs: int = 0) -> dict[str, Any]:
    e = s["energy_j"]
    w = cfg.weights
    return {
        "method": method, "load_mb": float(load), "seed": int(seed), "vehicles": int(vehicles), "uavs": int(uavs),
        "success_rate": s["success_rate"], "mean_delay_s": s["mean_delay_s"],
        "energy_flight_j": e["flight"], "energy_compute_j": e["compute"], "energy_comm_j": e["comm"],
        "objective": s["objective"], "coverage_metric": s["coverage_metric"],
        "weighted_energy": w.energy_fig_flight * e["flight"] + w.energy_fig_compute * e["compute"] + w.energy_fig_comm * e["comm"],
        "tasks": s["tasks"], "slots": s["slots"], "mean_normalized_delay": s["mean_normalized_delay"],
        "objective_without_macro": s["objective_without_macro"], "covered_vehicles": s["covered_vehicles"],
        "double_covered": s["double_covered"], "trajectory_fallbacks": s["trajectory_fallbacks"],
        "macro_calls": s["macro_calls"], "macro_kept": s["macro_kept"],
        "macro_kept_share": s["macro_kept"] / s["macro_calls"] if s["macro_calls"] else 0.0,
        "macro_llm_decisions": int(s.get("macro_decided_by", {}).get("llm", 0)),
        "macro_fallbacks": int(sum((s.get("macro_llm") or {}).get("fallback_reasons", {}).values())),
        "served_bit_share": s.get("served_bit_share", 0.0),
        "given_up": s.get("given_up", 0) / max(1, s["slots"]),     # tasks given up per slot (lp.objective = deadline)
        # unsafe moves per UAV-slot: rejected (fallback hover) / greedy move masked (MADQN)
        "trajectory_rejected_share": s["trajectory_fallbacks"] / max(1, s["slots"] * s["uavs"]),
        "trajectory_masked_share": s.get("trajectory_masked", 0) / max(1, s["slots"] * s["uavs"]),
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
                         "vehicles": cell.vehicles, "uavs": cell.uavs,
                         "coverage_metric": m["coverage_metric"], "covered_vehicles": m["covered_vehicles"],
                         "altitude_sum_m": float(np.sum(res.uav_pos[:, 2])), "e_flight_j": m["energy_j"]["flight"],
                         "success_rate": m["success_rate"], "mean_delay_s": m["mean_delay_s"],
                         "objective": m["objective"], "tasks": m["tasks"]})

    out = summ = None
    if artifacts is not None:
        base = Path(artifacts) / "runs" / cell.method
        base.mkdir(parents=True, exist_ok=True)
        stem = f"{fleet_tag(cell.vehicles, cell.uavs)}_load{fmt_load(cell.load_mb)}_seed{cell.seed}"
        out, summ = base / f"{stem}.mcap", base / f"{stem}.summary.json"
    t0 = time.perf_counter()
    s = run_replay(trace, cfg, cell.choice, seed=cell.seed, out=out, summary_json=summ, on_slot=on_slot,
                   stage_options=stage_options(cell.seed))
    row = summary_row(cell.method, cell.choice, cell.load_mb, cell.seed, s, cfg, cell.vehicles, cell.uavs)
    row.update(diag.result())
    return {"key": cell.key, "row": row, "per_slot": per_slot, "wall_s": time.perf_counter() - t0}


class Diagnostics:
    """Measured facts of a cell, over its slots (the eval's "why" sentences are made from these
    and the config only): shares of the load computed locally / at UAVs / at the BS, the BS load
    per slot and how much of it exceeds the BS capacity f_I Δt / c; of the failed tasks, the
    share whose local / UAV / BS branch missed the deadline, the share with a part dropped by a
    full node (``compute.overflow = drop``) and with a part over a link without rate; the Mb of
    BS and UAV parts dropped per slot; the tasks given up deliberately (when the offloading
    stage reports ``given_up``); and, with ``eval.bound``, the upper bound on the slot's
    success and served Mb on the cell's own links (``eval.bound.slot_bound``) and what the
    bound-guided schedule on those links achieves (``eval.bound.guided_rates``)."""

    def __init__(self, cfg: Config) -> None:
        cp = cfg.compute
        self.cfg = cfg
        self.cap_bs = cp.f_bs_hz * cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
        self.load = np.zeros(3)
        self.total = 0.0
        self.bs_over = 0.0
        self.late = np.zeros(3)
        self.failed = 0
        self.failed_dropped = 0
        self.failed_no_link = 0
        self.dropped_mb = np.zeros(2)      # [BS, UAV]
        self.slots = 0
        self.t_sum = np.zeros(3)       # branch completion times summed over the tasks that use the branch
        self.t_n = np.zeros(3)
        self.tasks = 0
        self.given_up: int | None = None
        self.guarded = 0            # slots where resources.guard compared the actor with the uniform mapping
        self.guard_uniform = 0      # … and kept the uniform mapping
        self.traj_guarded = 0       # slots where socp.guard compared the SOCP's plan with its alternative
        self.traj_alternative = 0   # … and kept the alternative (the ceiling)
        self.bound: list[dict[str, Any]] = []

    def add(self, res: Any) -> None:
        fin = res.final
        size = fin.problem.bits * 1e-6
        g, out = fin.solution.gamma, fin.outcome
        g = np.where(g > EPS_GAMMA, g, 0.0)
        part = (g * size[:, None]).sum(axis=0)
        self.load += part
        self.total += float(size.sum())
        self.bs_over += max(0.0, float(part[2]) - self.cap_bs)
        bad = out.active & ~out.success
        tmax = fin.problem.deadline_s
        self.late += [float((bad & (out.t_local > tmax)).sum()), float((bad & (out.t_uav > tmax)).sum()),
                      float((bad & (out.t_bs > tmax)).sum())]
        self.failed += int(bad.sum())
        self.tasks += int(out.active.sum())
        rates, assoc = fin.problem.rates, fin.problem.assoc
        no_bs = (g[:, 2] > 0) & ~(rates[:, 0] > 0)
        no_uav = (g[:, 1] > 0) & ((assoc < 0) | ~(rates[:, 1] > 0))
        drop_bs = (g[:, 2] > 0) & ~no_bs & ~np.isfinite(out.t_bs)
        drop_uav = (g[:, 1] > 0) & ~no_uav & ~np.isfinite(out.t_uav)
        self.failed_no_link += int((bad & (no_bs | no_uav)).sum())
        self.failed_dropped += int((bad & (drop_bs | drop_uav) & ~(no_bs | no_uav)).sum())
        self.dropped_mb += [float((g[:, 2] * size)[drop_bs & out.active].sum()),
                            float((g[:, 1] * size)[drop_uav & out.active].sum())]
        self.slots += 1
        for k, t in enumerate((out.t_local, out.t_uav, out.t_bs)):
            use = out.active & (g[:, k] > 0) & np.isfinite(t)
            self.t_sum[k] += float(t[use].sum())
            self.t_n[k] += float(use.sum())
        kept = res.metrics.get("resources_kept")
        if kept in ("actor", "uniform"):
            self.guarded += 1
            self.guard_uniform += int(kept == "uniform")
        tkept = res.metrics.get("trajectory_kept")
        if tkept in ("socp", "up", "down"):
            self.traj_guarded += 1
            self.traj_alternative += int(tkept != "socp")
        gu = res.metrics.get("given_up")
        if gu is not None:
            self.given_up = (self.given_up or 0) + (len(gu) if isinstance(gu, (list, tuple)) else int(gu))
        if self.cfg.eval.bound:
            b = slot_bound(fin.problem.bits * 1e-6, fin.problem.deadline_s, res.links.assoc, res.links.gain_db,
                           self.cfg, fin.alloc.time_units)
            gn, gmb = guided_rates(fin.problem.bits * 1e-6, fin.problem.deadline_s, res.links.assoc, res.links.gain_db,
                                   int(fin.problem.n_uavs), self.cfg, fin.alloc.time_units)
            m = res.metrics
            self.bound.append({"tasks": b.tasks, "successes": b.success_tasks, "served_mb": b.served_mb,
                               "offered_mb": b.offered_mb, "exact": b.exact, "method_successes": m["successes"],
                               "method_served_mb": m["served_mb"], "guided_successes": gn, "guided_served_mb": gmb})

    def result(self) -> dict[str, Any]:
        sh = self.load / self.total if self.total > 0 else np.zeros(3)
        lt = self.late / self.failed if self.failed else np.zeros(3)
        n = max(1, self.slots)
        tb = np.divide(self.t_sum, self.t_n, out=np.zeros(3), where=self.t_n > 0)
        out: dict[str, Any] = {
            "local_share": float(sh[0]), "uav_share": float(sh[1]), "bs_share": float(sh[2]),
            "mean_t_local_s": float(tb[0]), "mean_t_uav_s": float(tb[1]), "mean_t_bs_s": float(tb[2]),
            "bs_load_mb": float(self.load[2] / n), "bs_over_capacity_mb": self.bs_over / n,
            "failed_late_local": float(lt[0]), "failed_late_uav": float(lt[1]), "failed_late_bs": float(lt[2]),
            "failed_dropped": self.failed_dropped / self.failed if self.failed else 0.0,
            "failed_no_link": self.failed_no_link / self.failed if self.failed else 0.0,
            "dropped_bs_mb": float(self.dropped_mb[0] / n), "dropped_uav_mb": float(self.dropped_mb[1] / n),
            "overflow": self.cfg.compute.overflow,
            "given_up": self.given_up, "given_up_share": None,
            "bound_success_rate": None, "bound_served_bit_share": None, "gap_success_to_bound": None,
            "gap_served_to_bound": None, "bound_exact_share": None, "guided_success_rate": None,
            "guided_served_bit_share": None,
            "guard_uniform_share": self.guard_uniform / self.guarded if self.guarded else None,
            "trajectory_guard_share": self.traj_alternative / self.traj_guarded if self.traj_guarded else None,
        }
        if self.given_up is not None:
            out["given_up_share"] = self.given_up / self.tasks if self.tasks else 0.0
        if self.bound:
            bd = task_rates(self.bound)
            me = task_rates([{**b, "successes": b["method_successes"], "served_mb": b["method_served_mb"]}
                             for b in self.bound])
            gd = task_rates([{**b, "successes": b["guided_successes"], "served_mb": b["guided_served_mb"]}
                             for b in self.bound])
            out.update({"guided_success_rate": gd["success_rate"], "guided_served_bit_share": gd["served_bit_share"]})
            out.update({"bound_success_rate": bd["success_rate"], "bound_served_bit_share": bd["served_bit_share"],
                        "gap_success_to_bound": bd["success_rate"] - me["success_rate"],
                        "gap_served_to_bound": bd["served_bit_share"] - me["served_bit_share"],
                        "bound_exact_share": float(np.mean([b["exact"] for b in self.bound]))})
        return out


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
