"""Physical range checks on incoming state, and the limits a UAV command must keep.

A schema says what a message may look like; these checks say what the world may look like
(``[limits]`` and ``[uav]`` of the config):

* a ``vehicles`` message: at most ``limits.max_vehicles`` vehicles, each inside the area
  widened by ``limits.area_margin_m`` and no faster than ``limits.vehicle_speed_max_mps``;
* a ``uavs`` report: every UAV inside the flight box ``uav.{x,y,z}_{min,max}_m`` widened by
  ``limits.uav_margin_m``.

A message that breaks one is rejected whole as ``out_of_range`` (naming the first offending
field), by the daemon when it arrives and by the in-process replay when it reads the trace,
so both see the same slots.  :func:`command_violations` is the check a UAV applies before it
follows a command: inside the flight box and within one slot's move (``uav.l_max_h_m``,
``uav.l_max_v_m``) of where it is, within ``limits.command_tolerance_m``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from edgesched.core.config import Config
from edgesched.io.schemas import InputError


@dataclass(frozen=True)
class Limits:
    area_lo: float
    area_hi: float
    speed_max: float
    max_vehicles: int
    box_lo: tuple[float, float, float]       # flight box (no margin)
    box_hi: tuple[float, float, float]
    uav_margin: float
    l_max_h: float
    l_max_v: float
    tol: float

    @classmethod
    def from_config(cls, cfg: Config) -> "Limits":
        lim, u = cfg.limits, cfg.uav
        return cls(-lim.area_margin_m, cfg.area.size_m + lim.area_margin_m, lim.vehicle_speed_max_mps,
                   lim.max_vehicles, (u.x_min_m, u.y_min_m, u.z_min_m), (u.x_max_m, u.y_max_m, u.z_max_m),
                   lim.uav_margin_m, u.l_max_h_m, u.l_max_v_m, lim.command_tolerance_m)


def _first_outside(values: np.ndarray, lo: float, hi: float) -> int | None:
    bad = np.flatnonzero((values < lo) | (values > hi))
    return int(bad[0]) if bad.size else None


def vehicles_error(obj: Mapping[str, Any], lim: Limits, topic: str = "vehicles") -> InputError | None:
    items = obj["vehicles"]
    slot = obj.get("slot")
    if len(items) > lim.max_vehicles:
        return InputError("out_of_range", f"{len(items)} vehicles, more than limits.max_vehicles = {lim.max_vehicles}",
                          slot=slot, field="vehicles", topic=topic)
    if not items:
        return None
    a = np.array([(e["x"], e["y"], e["vx"], e["vy"]) for e in items], dtype=float).reshape(-1, 4)
    for col, name in ((0, "x"), (1, "y")):
        i = _first_outside(a[:, col], lim.area_lo, lim.area_hi)
        if i is not None:
            return InputError("out_of_range", f"{a[i, col]:g} m is outside the area [{lim.area_lo:g}, {lim.area_hi:g}] m",
                              slot=slot, field=f"vehicles[{i}].{name}", topic=topic)
    speed = np.hypot(a[:, 2], a[:, 3])
    i = _first_outside(speed, 0.0, lim.speed_max)
    if i is not None:
        return InputError("out_of_range", f"speed {speed[i]:.3f} m/s exceeds limits.vehicle_speed_max_mps = "
                          f"{lim.speed_max:g}", slot=slot, field=f"vehicles[{i}].vx", topic=topic)
    return None


def uavs_error(obj: Mapping[str, Any], lim: Limits, topic: str = "uavs") -> InputError | None:
    items = obj["uavs"]
    if not items:
        return None
    a = np.array([(e["x"], e["y"], e["z"]) for e in items], dtype=float).reshape(-1, 3)
    for col, name in enumerate("xyz"):
        lo, hi = lim.box_lo[col] - lim.uav_margin, lim.box_hi[col] + lim.uav_margin
        i = _first_outside(a[:, col], lo, hi)
        if i is not None:
            return InputError("out_of_range", f"UAV {items[i]['id']} at {name} = {a[i, col]:g} m, outside the flight "
                              f"box [{lo:g}, {hi:g}] m", slot=obj.get("slot"), field=f"uavs[{i}].{name}", topic=topic)
    return None


def range_error(kind: str, obj: Mapping[str, Any], lim: Limits, topic: str | None = None) -> InputError | None:
    """The ``out_of_range`` error of a validated state message, or None (tasks: always None)."""
    if kind == "vehicles":
        return vehicles_error(obj, lim, topic or kind)
    if kind == "uavs":
        return uavs_error(obj, lim, topic or kind)
    return None


def command_violations(pos: Any, here: Any | None, lim: Limits) -> list[str]:
    """Why a UAV at ``here`` (None: unknown) must not fly to ``pos`` (empty list: it may)."""
    p = np.asarray(pos, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        return ["not a finite 3-D position"]
    bad = []
    for k, name in enumerate("xyz"):
        if p[k] < lim.box_lo[k] - lim.tol or p[k] > lim.box_hi[k] + lim.tol:
            bad.append(f"{name} = {p[k]:g} m outside [{lim.box_lo[k]:g}, {lim.box_hi[k]:g}] m")
    if here is not None:
        h = np.asarray(here, dtype=float).reshape(-1)
        dh = float(np.hypot(p[0] - h[0], p[1] - h[1]))
        dz = abs(float(p[2] - h[2]))
        if dh > lim.l_max_h + lim.tol:
            bad.append(f"horizontal move {dh:.3f} m > {lim.l_max_h:g} m")
        if dz > lim.l_max_v + lim.tol:
            bad.append(f"vertical move {dz:.3f} m > {lim.l_max_v:g} m")
    return bad


def clamp_to_box(pos: Any, lim: Limits) -> np.ndarray:
    """``pos`` pulled into the flight box."""
    return np.clip(np.asarray(pos, dtype=float), np.asarray(lim.box_lo), np.asarray(lim.box_hi))
