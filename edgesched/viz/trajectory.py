"""Trajectory figures: UAV paths over the last slots (paper Fig. uav_trace) and fixed vs
variable altitude coverage in one slot (paper Fig. position_coverage).

Pure drawing functions on numpy arrays; they use ``matplotlib.figure.Figure`` with the Agg
canvas (no global pyplot state) and write PNGs without a timestamp, so the same data gives
the same file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from edgesched.core.config import Config
from edgesched.model.coverage import coverage_radius

ROAD_COLOURS = ("#4c72b0", "#dd8452")      # north-south, east-west
UAV_COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#bcbd22", "#2ca02c", "#d62728", "#8c564b", "#e377c2",
               "#17becf", "#7f7f7f")


@dataclass(frozen=True)
class CoverageView:
    """What one panel shows: UAV positions (U, 3), vehicle positions (M, 2) and the vehicle
    indices each UAV covers (claimed in UAV order)."""
    uav_pos: np.ndarray
    uav_ids: np.ndarray
    vehicle_pos: np.ndarray
    covered: Sequence[np.ndarray]
    title: str


def uav_colour(k: int) -> str:
    return UAV_COLOURS[k % len(UAV_COLOURS)]


def draw_roads(ax, cfg: Config) -> None:
    a = cfg.area
    for i, x in enumerate(a.road_x_m):
        ax.plot([x, x], [0, a.size_m], color=ROAD_COLOURS[0], lw=6, alpha=0.25, solid_capstyle="butt",
                label="north-south road" if i == 0 else None, zorder=1)
    for i, y in enumerate(a.road_y_m):
        ax.plot([0, a.size_m], [y, y], color=ROAD_COLOURS[1], lw=6, alpha=0.25, solid_capstyle="butt",
                label="east-west road" if i == 0 else None, zorder=1)
    ax.plot(a.bs_x_m, a.bs_y_m, marker="^", color="black", ms=9, ls="none", label="BS", zorder=5)


def _frame(ax, cfg: Config) -> None:
    s = cfg.area.size_m
    ax.set_xlim(-0.05 * s, 1.05 * s)
    ax.set_ylim(-0.05 * s, 1.05 * s)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_coverage(ax, view: CoverageView, cfg: Config) -> None:
    """Vehicles (coloured by the UAV that covers them, grey if none), UAVs and their discs."""
    draw_roads(ax, cfg)
    owner = np.full(view.vehicle_pos.shape[0], -1)
    for k, cov in enumerate(view.covered):
        owner[np.asarray(cov, int)] = k
    free = owner < 0
    ax.scatter(view.vehicle_pos[free, 0], view.vehicle_pos[free, 1], s=14, c="#999999", marker="o",
               label="vehicle (not covered)", zorder=3)
    radius = coverage_radius(view.uav_pos[:, 2], cfg.uav.theta_max_deg)
    for k in range(view.uav_pos.shape[0]):
        col = uav_colour(k)
        mine = owner == k
        ax.scatter(view.vehicle_pos[mine, 0], view.vehicle_pos[mine, 1], s=16, color=col, marker="o", zorder=3)
        ax.add_patch(Circle((view.uav_pos[k, 0], view.uav_pos[k, 1]), radius[k], facecolor=col, alpha=0.12,
                            edgecolor=col, lw=1.2, zorder=2))
        ax.plot(view.uav_pos[k, 0], view.uav_pos[k, 1], marker="X", color=col, ms=10, mec="black", mew=0.6,
                ls="none", zorder=6, label=f"UAV {int(view.uav_ids[k])}  z={view.uav_pos[k, 2]:.0f} m")
    ax.set_title(view.title, fontsize=10)
    _frame(ax, cfg)


def _save(fig: Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, format="png", dpi=110, metadata={"Software": None})
    return out


def plot_trajectories(out: str | Path, cfg: Config, paths: np.ndarray, last: CoverageView) -> Path:
    """Each UAV's path (``paths`` (T, U, 3), oldest first) over the last slots, with the last
    slot's vehicles, UAVs and coverage discs (paper Fig. uav_trace)."""
    fig = Figure(figsize=(8.8, 6.0))
    ax = fig.add_subplot(1, 1, 1)
    draw_coverage(ax, last, cfg)
    for k in range(paths.shape[1]):
        col = uav_colour(k)
        ax.plot(paths[:, k, 0], paths[:, k, 1], color=col, lw=1.6, zorder=4)
        ax.plot(paths[0, k, 0], paths[0, k, 1], marker="o", mfc="white", mec=col, ms=6, ls="none", zorder=5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.subplots_adjust(left=0.08, right=0.72, top=0.93, bottom=0.09)
    return _save(fig, out)


def plot_coverage_comparison(out: str | Path, cfg: Config, fixed: CoverageView, variable: CoverageView) -> Path:
    """Two panels: fixed altitude vs variable altitude in the same slot (paper Fig.
    position_coverage)."""
    fig = Figure(figsize=(12.5, 6.2))
    for i, view in enumerate((fixed, variable)):
        ax = fig.add_subplot(1, 2, i + 1)
        draw_coverage(ax, view, cfg)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.93, bottom=0.25, wspace=0.2)
    return _save(fig, out)
