"""How the views read one vehicle entry of an ``edgesched.Assignments`` record.

ALL reading of the record's link and outcome fields by ``edgesched.viz`` goes through the
three functions below, so a change of the record format is a change here only.  Two formats
are understood:

* frequency-only (schema v1): ``rbs_v2i`` / ``rbs_g2a`` = lists of RB indices, ``success``
  = bool (null without a task); the grid is ``channel.n_rb`` RBs × 1 time unit;
* time–frequency grid: ``cells_v2i`` / ``cells_g2a`` = lists of ``[rb_index, time_units]``
  pairs, the record's top-level ``"grid": {"n_rb": N, "time_units": T}``, and ``outcome`` =
  ``"served"`` (on time) | ``"late"`` (finished after its deadline) | ``"failed"`` (dropped /
  could not run) | null (no task) beside ``success``.

A link's *share* is the fraction of the slot's grid (N_RB · T cells) it holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from edgesched.core.config import Config

OUTCOMES: tuple[str, ...] = ("served", "late", "failed")
FAILED_T_S = 1e9     # records cap an infinite completion time (a task that could not run) at this


@dataclass(frozen=True)
class Grid:
    """The slot's resource grid: ``n_rb`` frequency RBs × ``time_units`` time units."""
    n_rb: int
    time_units: int = 1

    @property
    def cells(self) -> int:
        return max(int(self.n_rb) * int(self.time_units), 1)


def grid_of(record: Mapping[str, Any], cfg: Config) -> Grid:
    """The record's grid (its ``grid`` field), else the configured frequency-only grid."""
    g = record.get("grid")
    if isinstance(g, Mapping) and g.get("n_rb"):
        return Grid(int(g["n_rb"]), int(g.get("time_units") or 1))
    return Grid(cfg.channel.n_rb, 1)


def link_shares(vehicle: Mapping[str, Any], grid: Grid) -> dict[str, float]:
    """``{"v2i": share, "g2a": share}``: each link's fraction of the grid's cells."""
    out = {}
    for link in ("v2i", "g2a"):
        cells = vehicle.get(f"cells_{link}")
        if cells is not None:
            held = sum(int(units) for _rb, units in cells)
        else:
            held = len(vehicle.get(f"rbs_{link}") or ())
        out[link] = held / grid.cells
    return out


def outcome_of(vehicle: Mapping[str, Any]) -> str | None:
    """``"served"`` | ``"late"`` | ``"failed"`` | None (no task)."""
    if "outcome" in vehicle:
        o = vehicle["outcome"]
        return o if o in OUTCOMES else None
    s = vehicle.get("success")
    if s is None:
        return None
    if s:
        return "served"
    t = vehicle.get("t_sim_s")
    return "failed" if t is None or not float(t) < FAILED_T_S else "late"
