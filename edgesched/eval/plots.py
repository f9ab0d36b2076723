"""Figures of ``edgesched eval`` (paper §V), PNG with the Agg canvas (no pyplot state, no
timestamp: the same data gives the same file).

    delay_vs_load.png        mean task completion time vs load       (Fig. task_completion_time)
    energy_vs_load.png       weighted energy, stacked flight : computation : communication
                             = weights.energy_fig_* (0.3 : 1 : 100)  (Fig. energy_consumption)
    success_vs_load.png      task success rate vs load               (Fig. task_success_rate)
    objective_vs_load.png    objective per slot vs load              (Fig. object)
    coverage_rt.png          R_t per slot of the trajectory stages, and its mean
                                                                     (Fig. path_planning_performance)
    alloc_omega2_<w>.png     one slot's allocation: per-vehicle ratios, delay components,
                             BS / UAV / local load                   (Figs. AoIOver, DistOver)

Error bars are the sample standard deviation over the evaluation seeds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from edgesched.core.config import Config
from edgesched.core.contracts import StageChoice
from edgesched.eval.methods import label

COLOURS = {
    "proposed": "#d62728", "drl-resource": "#1f77b4", "madqn-traj": "#2ca02c", "full-madrl": "#9467bd",
    "maddpg-task": "#ff7f0e", "heuristic-macro": "#8c564b", "socp-fixed-alt": "#17becf", "madqn-fixed-alt": "#bcbd22",
}
EXTRA_COLOURS = ("#e377c2", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39")
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*", "h", "<", ">")
TRAJ_LABELS = {"socp": "SOCP (CVX)", "socp-fixed-alt": "SOCP, fixed altitude", "madqn": "MADQN",
               "madqn-fixed-alt": "MADQN, fixed altitude", "hover": "hover"}
DPI = 110


def colour(method: str, k: int) -> str:
    return COLOURS.get(method, EXTRA_COLOURS[k % len(EXTRA_COLOURS)])


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


def _stats(rows: list[dict[str, Any]], method: str, loads: Sequence[float], key: str) -> tuple[np.ndarray, np.ndarray]:
    mean, std = [], []
    for L in loads:
        v = np.array([float(r[key]) for r in rows if r["method"] == method and float(r["load_mb"]) == float(L)])
        mean.append(v.mean() if v.size else np.nan)
        std.append(v.std(ddof=1) if v.size > 1 else 0.0)
    return np.array(mean), np.array(std)


def metric_vs_load(path: Path, rows: list[dict[str, Any]], methods: dict[str, StageChoice], loads: Sequence[float],
                   key: str, ylabel: str, title: str) -> Path:

    n_seeds = max((sum(1 for r in rows if r["method"] == m and float(r["load_mb"]) == float(L))
                   for m in methods for L in loads), default=0)
    band = f" (mean ± std over {n_seeds} seeds)" if n_seeds > 1 else f" ({n_seeds} seed)"
    fig = Figure(figsize=(8.2, 4.4))
    ax = fig.add_subplot(1, 1, 1)
    if len(loads) == 1:            # one load: bars side by side, not points on top of each other
        for k, m in enumerate(methods):
            mean, std = _stats(rows, m, loads, key)
            ax.bar(k, mean[0], 0.7, yerr=std[0] if n_seeds > 1 else None, color=colour(m, k), capsize=3,
                   label=label(m))
        ax.set_xticks(range(len(methods)))
        ax.set_xticklabels([label(m) for m in methods], rotation=30, ha="right", fontsize=7.5)
        ax.set_xlabel(f"method, total load {loads[0]:g} Mb per slot")
    else:
        for k, m in enumerate(methods):
            mean, std = _stats(rows, m, loads, key)
            c = colour(m, k)
            ax.plot(loads, mean, color=c, marker=MARKERS[k % len(MARKERS)], ms=5, lw=1.6, label=label(m))
            if n_seeds > 1:
                ax.fill_between(loads, mean - std, mean + std, color=c, alpha=0.12, lw=0)
        ax.set_xlabel("total load per slot (Mb)")
        ax.set_xticks(list(loads))
    ax.set_ylabel(ylabel)
    ax.set_title(title + band, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)   # outside the axes
    return _save(fig, path)


def energy_vs_load(path: Path, rows: list[dict[str, Any]], methods: dict[str, StageChoice], loads: Sequence[float],
                   cfg: Config) -> Path:
    """Grouped, stacked bars: light = flight, medium = computation, dark = communication."""

    w = cfg.weights
    parts = (("energy_flight_j", w.energy_fig_flight, 0.35, "flight"),
             ("energy_compute_j", w.energy_fig_compute, 0.65, "computation"),
             ("energy_comm_j", w.energy_fig_comm, 1.0, "communication"))
    fig = Figure(figsize=(9.6, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    n = len(methods)
    width = 0.8 / max(n, 1)
    x0 = np.arange(len(loads))
    handles: list[Patch] = []
    for k, m in enumerate(methods):
        x = x0 - 0.4 + width * (k + 0.5)
        bottom = np.zeros(len(loads))
        for key, wt, alpha, _ in parts:
            mean, _ = _stats(rows, m, loads, key)
            ax.bar(x, wt * mean, width * 0.92, bottom=bottom, color=colour(m, k), alpha=alpha,
                   edgecolor="white", linewidth=0.4)
            bottom = bottom + wt * mean
        tm, ts = _stats(rows, m, loads, "weighted_energy")
        ax.errorbar(x, tm, yerr=ts, fmt="none", ecolor="black", elinewidth=0.8, capsize=2)
        handles.append(Patch(color=colour(m, k), label=label(m)))
    handles += [Patch(color="grey", alpha=alpha, label=f"{name} × {wt:g}") for _, wt, alpha, name in parts]
    ax.set_xticks(x0)
    ax.set_xticklabels([f"{L:g}" for L in loads])
    ax.set_xlabel("total load per slot (Mb)")
    ax.set_ylabel("weighted energy per slot (J)")
    ax.set_title(f"Energy vs load (flight : computation : communication = "
                 f"{w.energy_fig_flight:g} : {w.energy_fig_compute:g} : {w.energy_fig_comm:g})", fontsize=9.5)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return _save(fig, path)


def coverage_rt(path: Path, per_slot: list[dict[str, Any]], methods: dict[str, StageChoice]) -> Path | None:
    """R_t per slot of each distinct trajectory stage (mean ± std over loads and seeds) and
    its mean over all slots."""
    trajs: dict[str, str] = {}
    for m, ch in methods.items():
        trajs.setdefault(ch.trajectory, m)
    if not trajs or not per_slot:
        return None
    fig = Figure(figsize=(9.6, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    bx = fig.add_subplot(1, 2, 2)
    names, means, stds, cols = [], [], [], []
    for k, (traj, m) in enumerate(trajs.items()):
        recs = [p for p in per_slot if p["method"] == m]
        slots = sorted({int(p["slot"]) for p in recs})
        by = {s: [float(p["coverage_metric"]) for p in recs if int(p["slot"]) == s] for s in slots}
        mu = np.array([np.mean(by[s]) for s in slots])
        sd = np.array([np.std(by[s], ddof=1) if len(by[s]) > 1 else 0.0 for s in slots])
        c = colour(m, k)
        ax.plot(slots, mu, color=c, lw=1.5, label=TRAJ_LABELS.get(traj, traj))
        ax.fill_between(slots, mu - sd, mu + sd, color=c, alpha=0.15, lw=0)
        allv = np.array([float(p["coverage_metric"]) for p in recs])
        # per-cell means → std over cells (load × seed)
        cells = {(p["load_mb"], p["seed"]) for p in recs}
        cm = [np.mean([float(p["coverage_metric"]) for p in recs if (p["load_mb"], p["seed"]) == ck]) for ck in sorted(cells)]
        names.append(TRAJ_LABELS.get(traj, traj))
        means.append(float(allv.mean()))
        stds.append(float(np.std(cm, ddof=1)) if len(cm) > 1 else 0.0)
        cols.append(c)
    ax.set_xlabel("slot")
    ax.set_ylabel("R_t")
    n_cells = len({(p["load_mb"], p["seed"]) for p in per_slot})
    ax.set_title("Coverage metric R_t per slot" + (f" (mean, band ± std over {n_cells} load × seed runs)"
                                                   if n_cells > 1 else " (one run)"), fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _labelled_bars(bx, names, means, cols, yerr=stds)
    bx.set_ylabel("mean R_t per slot")
    bx.set_title("Average coverage metric", fontsize=9.5)
    bx.grid(alpha=0.3, axis="y")
    return _save(fig, path)


def _labelled_bars(ax, names: list[str], values: list[float], colors: list[str], yerr: list[float] | None = None) -> np.ndarray:
    """Bars with their value on top and the names as rotated tick labels; returns the x positions."""
    x = np.arange(len(names))
    ax.bar(x, values, yerr=yerr, color=colors, capsize=3 if yerr is not None else 0)
    for xi, val in zip(x, values):
        ax.text(xi, val, f"{val:.2f}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=20, ha="right", fontsize=8)
    return x


def allocation_figure(path: Path, v: dict[str, Any]) -> Path:
    """Paper Figs. AoIOver / DistOver: (a) per-vehicle ratios, (b) delay components,
    (c) load on the BS, each UAV and the vehicles (local) with the per-slot capacities."""

    fig = Figure(figsize=(14.0, 4.3))
    a, b, c = (fig.add_subplot(1, 3, i) for i in (1, 2, 3))
    n = len(v["vehicle_ids"])
    x = np.arange(n)
    ticks = [f"{vid}" + ("" if u >= 0 else "*") for vid, u in zip(v["vehicle_ids"], v["uav"])]
    gl, gu, gb = (np.array(v[k]) for k in ("gamma_local", "gamma_uav", "gamma_bs"))
    a.bar(x, gl, color="#2ca02c", label="local γ^o")
    a.bar(x, gu, bottom=gl, color="#ff7f0e", label="UAV γ^u")
    a.bar(x, gb, bottom=gl + gu, color="#1f77b4", label="BS γ^I")
    a.set_ylim(0, 1.05)
    a.set_title("(a) vehicle allocation ratios", fontsize=10)
    a.set_xlabel("vehicle id (* = no UAV coverage)")
    a.set_ylabel("share of the task")
    w = 0.27
    for off, key, col, name in ((-w, "t_local_s", "#2ca02c", "local"), (0, "t_uav_s", "#ff7f0e", "UAV (tx + queue + compute)"),
                                (w, "t_bs_s", "#1f77b4", "BS (tx + queue + compute)")):
        b.bar(x + off, v[key], w, color=col, label=name)
    b.axhline(v["deadline_s"], color="red", lw=1, ls="--", label="deadline T_max")
    b.set_title("(b) vehicle delay components", fontsize=10)
    b.set_xlabel("vehicle id")
    b.set_ylabel("completion time (s)")
    nodes = ["BS"] + [f"UAV {u}" for u in range(len(v["load_uav_mb"]))] + ["local (all)"]
    loads = [v["load_bs_mb"]] + list(v["load_uav_mb"]) + [v["load_local_mb"]]
    caps = [v["cap_bs_mb"]] + [v["cap_uav_mb"]] * len(v["load_uav_mb"]) + [None]
    cols = ["#1f77b4"] + ["#ff7f0e"] * len(v["load_uav_mb"]) + ["#2ca02c"]
    xn = _labelled_bars(c, nodes, loads, cols)
    for xi, cap in zip(xn, caps):
        if cap is not None:
            c.hlines(cap, xi - 0.4, xi + 0.4, colors="red", linestyles="--", lw=1)
    c.set_ylabel("load (Mb), red dashes = capacity f Δt / c")
    c.set_title("(c) load distribution", fontsize=10)
    for ax in (a, b):
        ax.set_xticks(x)
        ax.set_xticklabels(ticks, rotation=90, fontsize=7)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3, axis="y")
    c.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{label(v['method'])}, ω2 = {v['omega2']:g}, slot {v['slot']}, load {v['load_mb']:g} Mb: "
                 f"success {v['success_rate']:.3f}, mean delay {v['mean_delay_s']:.3f} s", fontsize=10)
    return _save(fig, path)


def fleet_scaling(path: Path, rows: list[dict[str, Any]], methods: dict[str, StageChoice],
                  fleets: Sequence[tuple[int, int]]) -> Path:
    """Success rate, delay and R_t per fleet (mean ± std over loads and seeds) of every method."""
    fig = Figure(figsize=(13.0, 4.2))
    names = [f"{v} veh\n{u} UAV" for v, u in fleets]
    x = np.arange(len(fleets))
    for i, (key, ylabel) in enumerate((("success_rate", "task success rate"), ("mean_delay_s", "mean delay (s)"),
                                       ("coverage_metric", "R_t per slot"))):
        ax = fig.add_subplot(1, 3, i + 1)
        for k, m in enumerate(methods):
            vals = [[float(r[key]) for r in rows if r["method"] == m and int(r["vehicles"]) == v and int(r["uavs"]) == u]
                    for v, u in fleets]
            mean = np.array([np.mean(a) if a else np.nan for a in vals])
            std = np.array([np.std(a, ddof=1) if len(a) > 1 else 0.0 for a in vals])
            c = colour(m, k)
            ax.errorbar(x, mean, yerr=std, color=c, marker=MARKERS[k % len(MARKERS)], ms=5, lw=1.4, capsize=3,
                        label=label(m))
        ax.set_xticks(x)
        ax.set_xticklabels(names, fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle("Fleet scaling (mean ± std over loads and seeds)", fontsize=10)
    return _save(fig, path)


def eval_figures(out_dir: Path, rows: list[dict[str, Any]], per_slot: list[dict[str, Any]], views: list[dict[str, Any]],
                 methods: dict[str, StageChoice], loads: Sequence[float], cfg: Config) -> list[Path]:
    out_dir = Path(out_dir)
    figs = [
        metric_vs_load(out_dir / "delay_vs_load.png", rows, methods, loads, "mean_delay_s", "mean task completion time (s)",
                       "Delay vs load"),
        energy_vs_load(out_dir / "energy_vs_load.png", rows, methods, loads, cfg),
        metric_vs_load(out_dir / "success_vs_load.png", rows, methods, loads, "success_rate", "task success rate",
                       "Success rate vs load"),
        metric_vs_load(out_dir / "objective_vs_load.png", rows, methods, loads, "objective", "objective per slot",
                       "Total objective vs load"),
    ]
    p = coverage_rt(out_dir / "coverage_rt.png", per_slot, methods)
    if p is not None:
        figs.append(p)
    for v in views:
        figs.append(allocation_figure(out_dir / f"alloc_omega2_{v['omega2']:g}.png", v))
    return figs
