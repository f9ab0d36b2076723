"""``edgesched eval --report``: ``report.md`` with the tables, the paper's checks and the figures."""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Sequence

from edgesched.core.config import Config, config_hash
from edgesched.core.contracts import StageChoice
from edgesched.eval.checks import _rows_overflow
from edgesched.eval.methods import LABELS, fmt_load, label
from edgesched.eval.results import EvalResult, aggregate

TABLES = (
    ("success_rate", "Task success rate", "{:.4f}"),
    ("mean_delay_s", "Mean task completion time (s)", "{:.4f}"),
    ("objective", "Objective per slot (ω1 Σ T/T_max + ω2 E + ω3 Σ ξ)", "{:.3f}"),
    ("weighted_energy", "Weighted energy per slot (J), 0.3 · flight + 1 · computation + 100 · communication", "{:.1f}"),
    ("energy_flight_j", "Flight energy per slot (J)", "{:.1f}"),
    ("energy_compute_j", "Computation energy per slot (J)", "{:.1f}"),
    ("energy_comm_j", "Communication energy per slot (J)", "{:.4f}"),
    ("coverage_metric", "Coverage metric R_t per slot", "{:.3f}"),
    ("served_bit_share", "Served-bit share (Mb of tasks on time / Mb offered)", "{:.4f}"),
    ("bound_success_rate", "Upper bound on the success rate (any schedule on the method's own links, eval.bound)", "{:.4f}"),
    ("gap_success_to_bound", "Gap to the upper bound: success rate (bound − method)", "{:.4f}"),
    ("bound_served_bit_share", "Upper bound on the served-bit share (any schedule on the method's own links)", "{:.4f}"),
    ("gap_served_to_bound", "Gap to the upper bound: served-bit share (bound − method)", "{:.4f}"),
    ("given_up_share", "Tasks given up deliberately by the offloading stage (share of tasks)", "{:.4f}"),
    ("guard_uniform_share", "Slots where resources.guard kept the uniform mapping over the DDPG actor's (share of guarded slots)", "{:.3f}"),
    ("trajectory_guard_share", "Slots where socp.guard kept an alternative (the plan raised or lowered) over the SOCP's plan (share of guarded slots)", "{:.3f}"),
    ("macro_kept_share", "Kept-adjustment share (slots whose macro-adjusted allocation was published / macro calls)", "{:.3f}"),
    ("macro_llm_decisions", "Slots decided by the LLM itself (per trace)", "{:.1f}"),
    ("macro_fallbacks", "LLM fallbacks to the heuristic (per trace; by reason in the cells' summaries)", "{:.1f}"),
    ("trajectory_rejected_share", "Unsafe moves rejected (safe hover instead) per UAV-slot", "{:.4f}"),
    ("trajectory_masked_share", "MADQN: greedy moves that were unsafe (masked; another safe move taken) per UAV-slot", "{:.4f}"),
    ("local_share", "Diagnostics: share of the load computed on the vehicles (local)", "{:.3f}"),
    ("bs_share", "Diagnostics: share of the load computed at the BS", "{:.3f}"),
    ("bs_over_capacity_mb", "Diagnostics: BS load above its capacity f_I Δt / c per slot (Mb)", "{:.2f}"),
    ("failed_late_local", "Diagnostics: share of the failed tasks whose local part is late", "{:.3f}"),
    ("failed_late_uav", "Diagnostics: share of the failed tasks whose UAV part is late", "{:.3f}"),
    ("failed_late_bs", "Diagnostics: share of the failed tasks whose BS part is late", "{:.3f}"),
    ("failed_dropped", "Diagnostics: share of the failed tasks with a part dropped by a full node "
                       "(compute.overflow = {overflow})", "{:.3f}"),
    ("failed_no_link", "Diagnostics: share of the failed tasks with a part on a link without rate", "{:.3f}"),
    ("dropped_bs_mb", "Diagnostics: Mb of BS parts dropped per slot (compute.overflow = {overflow})", "{:.2f}"),
    ("dropped_uav_mb", "Diagnostics: Mb of UAV parts dropped per slot (compute.overflow = {overflow})", "{:.2f}"),
)
FIGURES = (
    ("delay_vs_load.png", "Delay vs load (paper Fig. task_completion_time)"),
    ("energy_vs_load.png", "Weighted energy vs load (paper Fig. energy_consumption)"),
    ("success_vs_load.png", "Success rate vs load (paper Fig. task_success_rate)"),
    ("objective_vs_load.png", "Objective vs load (paper Fig. object)"),
    ("coverage_rt.png", "R_t per slot of the trajectory stages (paper Fig. path_planning_performance)"),
)


def _table(agg: dict, methods: dict[str, StageChoice], loads: Sequence[float], key: str, fmt: str) -> list[str]:
    head = "| method | " + " | ".join(f"{fmt_load(L)} Mb" for L in loads) + " |"
    lines = [head, "|---|" + "---:|" * len(loads)]
    for m in methods:
        cells = []
        for L in loads:
            d = agg.get(m, {}).get(fmt_load(L), {}).get(key)
            if d is None:
                cells.append("–")
            elif d["n"] > 1:
                cells.append(f"{fmt.format(d['mean'])} ± {fmt.format(d['std'])}")
            else:
                cells.append(fmt.format(d["mean"]))
        lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
    return lines


def _gap_table(agg: dict, methods: dict[str, StageChoice], loads: Sequence[float]) -> list[str]:
    head = "| method | " + " | ".join(f"{fmt_load(L)} Mb: success / guided / bound (gap) | served / guided / bound (gap)"
                                      for L in loads) + " |"
    lines = [head, "|---|" + "---:|---:|" * len(loads)]
    for m in methods:
        cells = []
        for L in loads:
            d = agg.get(m, {}).get(fmt_load(L), {})
            for k, g, b in (("success_rate", "guided_success_rate", "bound_success_rate"),
                            ("served_bit_share", "guided_served_bit_share", "bound_served_bit_share")):
                if k in d and b in d:
                    gv = f"{d[g]['mean']:.3f}" if g in d else "–"
                    cells.append(f"{d[k]['mean']:.3f} / {gv} / {d[b]['mean']:.3f} ({d[b]['mean'] - d[k]['mean']:.3f})")
                else:
                    cells.append("–")
        lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
    return lines


def write_report(res: EvalResult, methods: dict[str, StageChoice], loads: Sequence[float], seeds: Sequence[int],
                 slots: int, cfg: Config, command: str, fleet: tuple[int, int] | None = None) -> Path:
    agg = aggregate(res.rows)
    n_veh, n_uav = fleet or (cfg.fleet.n_vehicles, cfg.fleet.n_uavs)
    L: list[str] = ["# Evaluation (paper §V)", ""]
    L += ["Produced by", "", "```sh", command or "edgesched eval", "```", ""]
    L += [f"Wall time {res.wall_s:.0f} s on this machine ({platform.machine()}, Python {platform.python_version()}); "
          f"config hash `{config_hash(cfg)}`.  For each load and each evaluation seed a trace of {slots} slots "
          f"({n_veh} vehicles, {n_uav} UAVs, constant load) is generated with generator "
          f"seed {', '.join(str(s) for s in seeds)} (`eval.seed_base` = {cfg.eval.seed_base}; training traces use "
          f"seeds 100 … 999, the held-out replay traces seeds 1 and 2).  Every method replays every trace through "
          f"the same pipeline; ± is the sample standard deviation over seeds.  The paper's LVM-Traj needs a large "
          f"vision model that cannot run here and is left out.", ""]
    L += ["## Methods", "", "| id | name | trajectory | resources | macro | offload |", "|---|---|---|---|---|---|"]
    for m, ch in methods.items():
        L.append(f"| `{m}` | {LABELS.get(m, m)} | {ch.trajectory} | {ch.resources} | {ch.macro} | {ch.offload} |")
    L += ["", "## The paper's findings, checked", "", "| finding | result | numbers |", "|---|---|---|"]
    for c in res.checks:
        mark = {"pass": "**pass**", "fail": "**FAIL**", "n/a": "n/a"}[c["status"]]
        L.append(f"| {c['name']} | {mark} | {c['detail']} |")
    L.append("")
    whys = [c for c in res.checks if c["status"] == "fail" and c.get("why")]
    if whys:
        L += ["Why the failed findings fail here:", ""]
        L += [f"- *{c['name']}*: {c['why']}" for c in whys]
        L.append("")
    overflow = _rows_overflow(res.rows, methods, cfg.compute.overflow)
    if any(r.get("bound_success_rate") is not None for r in res.rows):
        L += ["## Gap to the upper bound", "",
              "Per load and method: the measured success rate and served-bit share; what the bound-guided schedule "
              "achieves on the same links (an executed schedule built from the bound's solution: a lower bound on the "
              "best possible); the upper bound (no schedule on the method's own UAV positions and links completes more "
              "tasks or Mb in time: `edgesched.eval.bound.slot_bound`, described in docs/evaluation.md); and the gap "
              "(bound − method).  Means over seeds.", ""]
        L += _gap_table(agg, methods, loads) + [""]
    for key, title, fmt in TABLES:
        if not any(agg.get(m, {}).get(fmt_load(x), {}).get(key) for m in methods for x in loads):
            continue            # not measured in this run (no bound, no given_up, an older run's rows)
        L += [f"## {title.format(overflow=overflow)}", ""] + _table(agg, methods, loads, key, fmt) + [""]
    L += ["## Figures", ""]
    for f, title in FIGURES:
        if (res.out_dir / f).is_file():
            L += [f"### {title}", "", f"![{title}]({f})", ""]
    for v in res.views:
        f = f"alloc_omega2_{v['omega2']:g}.png"
        L += [f"### Single-slot allocation, ω2 = {v['omega2']:g} ({label(v['method'])}, slot {v['slot']}, "
              f"{v['load_mb']:g} Mb)", "",
              f"BS load {v['load_bs_mb']:.2f} / {v['cap_bs_mb']:g} Mb, UAV loads "
              f"{', '.join(f'{x:.2f}' for x in v['load_uav_mb'])} / {v['cap_uav_mb']:g} Mb each, local "
              f"{v['load_local_mb']:.2f} Mb; success {v['success_rate']:.3f}, mean delay {v['mean_delay_s']:.3f} s, "
              f"objective {v['objective']:.3f}.", "", f"![allocation ω2 = {v['omega2']:g}]({f})", ""]
    L += ["## Files", "", "`results.csv` (one row per method × load × seed), `per_slot.csv` (per-slot R_t, success, "
          "delay, objective), `summary.json` (aggregates and checks), `alloc_omega2_*.json` (allocation-view data), "
          "`timings.json` (wall time per cell; the only file that changes between identical runs besides this "
          "report's wall time).", ""]
    path = res.out_dir / "report.md"
    path.write_text("\n".join(L))
    return path


def write_fleet_index(res: EvalResult, methods: dict[str, StageChoice], loads: Sequence[float],
                      seeds: Sequence[int], slots: int, cfg: Config, command: str,
                      fleets: Sequence[tuple[int, int]]) -> Path:
    """``report.md`` of an evaluation over several fleets: the fleet-scaling figure, a
    success / delay table per fleet (mean over loads and seeds) and links to each fleet's
    own report in ``fleet_v<V>_u<U>/``."""
    L: list[str] = ["# Evaluation over fleets (paper §V)", "", "Produced by", "", "```sh", command or "edgesched eval",
                    "```", ""]
    L += [f"Wall time {res.wall_s:.0f} s on this machine ({platform.machine()}, Python {platform.python_version()}); "
          f"config hash `{config_hash(cfg)}`.  Fleets: "
          + ", ".join(f"{v} vehicles × {u} UAVs" for v, u in fleets)
          + f"; loads {', '.join(fmt_load(x) for x in loads)} Mb; seeds {', '.join(str(s) for s in seeds)}; "
          f"{slots} slots per trace.  Each (fleet, load, seed) has its own generated held-out trace.", ""]
    L += ["## Scaling", "", "![fleet scaling](fleet_scaling.png)", ""]
    for key, title, fmt in (("success_rate", "Task success rate", "{:.4f}"),
                            ("mean_delay_s", "Mean task completion time (s)", "{:.4f}"),
                            ("coverage_metric", "Coverage metric R_t per slot", "{:.3f}")):
        L += [f"### {title} (mean over loads and seeds)", "",
              "| method | " + " | ".join(f"{v} veh / {u} UAV" for v, u in fleets) + " |",
              "|---|" + "---:|" * len(fleets)]
        for m in methods:
            cells = []
            for v, u in fleets:
                xs = [float(r[key]) for r in res.rows if r["method"] == m and int(r["vehicles"]) == v
                      and int(r["uavs"]) == u]
                cells.append(fmt.format(sum(xs) / len(xs)) if xs else "–")
            L.append(f"| {label(m)} | " + " | ".join(cells) + " |")
        L.append("")
    L += ["## Per fleet", ""]
    for v, u in fleets:
        tag = f"v{v}_u{u}"
        mine = [c for c in res.checks if c.get("fleet") == tag]
        passed = sum(c["status"] == "pass" for c in mine)
        L.append(f"- [{v} vehicles, {u} UAVs](fleet_{tag}/report.md): {passed} of {len(mine)} findings pass")
    L.append("")
    path = res.out_dir / "report.md"
    path.write_text("\n".join(L))
    return path
