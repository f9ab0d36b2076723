"""Running a trajectory stage alone over vehicle positions (no links, resources or LP):
used by ``benchmarks/trajectory.py``, ``edgesched plot coverage`` and the tests.

Slots come either from an MCAP trace (``iter_slots``) or are generated in memory by the
trace generator (``io.generate``; same seed → same slots as the written trace)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import TrajectoryInput
from edgesched.model.coverage import coverage_mask, r_t_terms


@dataclass(frozen=True)
class TrajSlot:
    slot: int
    vehicle_ids: np.ndarray     # (M,)
    vehicle_pos: np.ndarray     # (M, 2)
    size_mb: np.ndarray         # (M,)


@dataclass(frozen=True)
class Scenario:
    uav_ids: np.ndarray         # (U,)
    uav_pos0: np.ndarray        # (U, 3) at the start
    slots: list[TrajSlot]
    source: str                 # trace path or "synthetic(...)"


def synthetic_scenario(cfg: Config, n_slots: int, seed: int = 0, n_vehicles: int | None = None,
                       loads: list[float] | None = None, n_uavs: int | None = None) -> Scenario:
    """The slots ``edgesched trace generate`` would write (``io.generate.generate_slots``:
    mobility, task loads, UAV start spread), kept in memory.  Seeds 1 and 2 are the
    held-out evaluation traces: never tune on them."""
    from edgesched.io.generate import generate_slots

    nv = cfg.fleet.n_vehicles if n_vehicles is None else n_vehicles
    nu = cfg.fleet.n_uavs if n_uavs is None else n_uavs
    out, fleet = [], None
    for k, _t, veh, tk, uavs in generate_slots(cfg, n_slots, nv, nu, loads or [cfg.tasks.load_mb], seed):
        fleet = fleet or uavs
        out.append(TrajSlot(k, veh.ids, veh.pos, tk.size_mb))
    assert fleet is not None
    return Scenario(np.asarray(fleet.ids, np.int64), np.asarray(fleet.pos, float), out,
                    f"synthetic(seed={seed}, vehicles={nv}, uavs={nu}, slots={n_slots}, loads={loads or [cfg.tasks.load_mb]})")


def trace_scenario(path: str | Path, cfg: Config, n_slots: int | None = None) -> Scenario:
    """Slots of an MCAP trace (bad slots are skipped); UAVs start at the first report."""
    from edgesched.io.schemas import InputError
    from edgesched.io.trace import iter_slots

    out, ids, pos0 = [], None, None
    for item in iter_slots(str(path), cfg):
        if isinstance(item, InputError):
            continue
        if ids is None:
            ids, pos0 = np.asarray(item.uavs.ids, np.int64), np.asarray(item.uavs.pos, float)
        out.append(TrajSlot(int(item.slot), item.vehicles.ids, item.vehicles.pos, item.tasks.size_mb))
        if n_slots is not None and len(out) >= n_slots:
            break
    if ids is None:
        raise ValueError(f"{path}: no readable slot")
    return Scenario(ids, pos0, out, str(path))


@dataclass
class RunStats:
    """Per-slot series of a trajectory policy over a scenario."""
    policy: str
    covered: list[int] = field(default_factory=list)        # vehicles inside ≥ 1 disc
    double: list[int] = field(default_factory=list)         # vehicles inside ≥ 2 discs
    r_t: list[float] = field(default_factory=list)
    e_flight: list[float] = field(default_factory=list)
    mean_z: list[float] = field(default_factory=list)
    fallbacks: int = 0
    solve_ms: list[float] = field(default_factory=list)     # per UAV and slot, everything included
    solver_ms: list[float] = field(default_factory=list)    # per UAV and slot, the solver's own time
    iterations: list[int] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)   # (U, 3) per slot, after the move
    min_separation: float = float("inf")

    def summary(self, skip: int = 0) -> dict[str, Any]:
        def mean(x: list) -> float:
            x = x[skip:]
            return float(np.mean(x)) if len(x) else float("nan")
        return {"policy": self.policy, "slots": len(self.covered), "covered_mean": mean(self.covered),
                "double_mean": mean(self.double), "r_t_mean": mean(self.r_t), "e_flight_mean_j": mean(self.e_flight),
                "altitude_mean_m": mean(self.mean_z), "fallbacks": self.fallbacks,
                "min_separation_m": self.min_separation}


def run_policy(policy: Any, scenario: Scenario, cfg: Config, n_slots: int | None = None,
               keep_positions: bool = False) -> RunStats:
    """Feed the scenario's slots to ``policy.plan`` in order; the UAVs move as commanded."""
    stats = RunStats(getattr(policy, "name", type(policy).__name__))
    pos = np.asarray(scenario.uav_pos0, float).copy()
    slots: Iterable[TrajSlot] = scenario.slots if n_slots is None else scenario.slots[:n_slots]
    for s in slots:
        res = policy.plan(TrajectoryInput(s.slot, scenario.uav_ids, pos, s.vehicle_ids, s.vehicle_pos, s.size_mb))
        new = np.asarray(res.pos, float)
        terms = r_t_terms(s.vehicle_pos, new, pos, cfg)
        alpha = coverage_mask(s.vehicle_pos, new, cfg)
        stats.covered.append(int(terms["covered"]))
        stats.double.append(int((alpha.sum(axis=0) >= 2).sum()) if alpha.size else 0)
        stats.r_t.append(terms["r_t"])
        stats.e_flight.append(terms["e_flight_j"])
        stats.mean_z.append(float(new[:, 2].mean()))
        stats.fallbacks += int(res.fallbacks)
        stats.solve_ms.extend(float(x) for x in res.solve_ms)
        stats.solver_ms.extend(float(x) for x in res.info.get("solver_ms", []))
        stats.iterations.extend(int(x) for x in res.info.get("iterations", []))
        if new.shape[0] > 1:
            d = np.hypot(*(new[:, None, :2] - new[None, :, :2]).transpose(2, 0, 1))
            stats.min_separation = min(stats.min_separation, float(d[np.triu_indices(new.shape[0], 1)].min()))
        if keep_positions:
            stats.positions.append(new.copy())
        pos = new
    return stats
