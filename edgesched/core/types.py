"""The typed, numpy-backed records that flow between the stages of one slot.

Arrays are aligned by position: ``Vehicles.ids[i]``, ``Tasks.size_mb[i]`` and every
per-vehicle array of a stage's output refer to the same vehicle ``i`` of the slot.
Links are indexed ``(vehicle, link)`` with ``link`` 0 = V2I (to the BS) and 1 = G2A
(to the vehicle's associated UAV).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

V2I, G2A = 0, 1
LINK_NAMES = ("v2i", "g2a")
LOCAL, UAV, BS = 0, 1, 2          # columns of the offloading ratios γ = [γ^o, γ^u, γ^I]
BRANCH_NAMES = ("local", "uav", "bs")


def id_key(v: Any) -> tuple[int, Any]:
    """Canonical order of external vehicle ids (int or str): integers first, by value, then
    strings, by code point.  Messages and slot arrays are sorted by it."""
    return (1, v) if isinstance(v, str) else (0, int(v))


@dataclass(frozen=True)
class Vehicles:
    """The vehicles of a slot, sorted by external id (:func:`id_key`).

    ``ids`` are the internal indices the stages work with (int64, stable while a vehicle
    stays; ``edgesched.io.ids.VehicleIds`` maps external ids to them); ``ext`` are the
    external ids of the messages (int or str), ``None`` when they equal ``ids``.  ``road``
    holds the messages' road ids as given (int64, or objects when any is a string such
    as a SUMO edge id); no stage reads it."""
    ids: np.ndarray        # (M,) int64 internal indices
    pos: np.ndarray        # (M, 2) m
    vel: np.ndarray        # (M, 2) m/s
    heading: np.ndarray    # (M,) rad, atan2(vy, vx)
    road: np.ndarray       # (M,) road id (int64, or object for string ids)
    ext: tuple | None = None   # (M,) external ids (int or str); None: the same as ``ids``

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def external_ids(self) -> list:
        """The external id of every vehicle, aligned with ``ids`` (Python int or str)."""
        return list(self.ext) if self.ext is not None else [int(i) for i in np.asarray(self.ids).tolist()]


def as_id_array(values: Sequence[Any]) -> np.ndarray:
    """Ids (or road ids) as an array: int64 when all are integers, else objects."""
    vals = list(values)
    if all(not isinstance(v, str) for v in vals):
        return np.array([int(v) for v in vals], dtype=np.int64)
    out = np.empty(len(vals), dtype=object)
    out[:] = vals
    return out


@dataclass(frozen=True)
class Tasks:
    size_mb: np.ndarray     # (M,) aligned with Vehicles.ids
    deadline_s: np.ndarray  # (M,)

    @property
    def bits(self) -> np.ndarray:
        return self.size_mb * 1e6


@dataclass(frozen=True)
class Uavs:
    ids: np.ndarray    # (U,) int64
    pos: np.ndarray    # (U, 3) m


@dataclass(frozen=True)
class SlotInput:
    """Everything known about one slot before scheduling it."""
    slot: int
    t: float
    vehicles: Vehicles
    tasks: Tasks
    uavs: Uavs


@dataclass(frozen=True)
class TrajectoryResult:
    pos: np.ndarray                  # (U, 3) commanded positions for this slot
    covered: list[np.ndarray]        # per UAV: vehicle indices it claims (after masking)
    fallbacks: int = 0               # UAVs that hovered because a solve/check failed
    solve_ms: list[float] = field(default_factory=list)  # per-UAV solve time
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Links:
    """Link state of a slot, given UAV and vehicle positions (system model)."""
    alpha: np.ndarray          # (U, M) bool, vehicle m inside UAV u's coverage
    assoc: np.ndarray          # (M,) int, associated UAV index or -1 (eq. Ψ)
    gain_db: np.ndarray        # (M, 2, N_RB) per-RB channel gain over noise at 0 dBm, dB
    g2a_pathloss_db: np.ndarray  # (M,) average G2A path loss to the associated UAV (nan if none)
    v2i_pathloss_db: np.ndarray  # (M,)

    @property
    def has_g2a(self) -> np.ndarray:
        return self.assoc >= 0


@dataclass(frozen=True)
class Allocation:
    """Resource blocks and transmit powers (the output of the resources stage).

    ``rb_link[r]`` is the link that owns RB ``r`` encoded ``2*m + link``, or -1 if free.
    """
    rb_link: np.ndarray      # (N_RB,) int64
    power_dbm: np.ndarray    # (M, 2)

    def counts(self, n_vehicles: int) -> np.ndarray:
        """(M, 2) number of RBs held by each link."""
        owned = self.rb_link[self.rb_link >= 0]
        return np.bincount(owned, minlength=2 * n_vehicles).reshape(n_vehicles, 2)


@dataclass(frozen=True)
class OffloadSolution:
    gamma: np.ndarray        # (M, 3) [γ^o, γ^u, γ^I]
    t_pred: np.ndarray       # (M,) completion time predicted by the LP (with Q̂)
    xi_pred: np.ndarray      # (M,) deadline slack ξ predicted by the LP
    objective: float         # LP objective value
    status: str = "optimal"


@dataclass(frozen=True)
class Outcome:
    """What actually happens when the slot is executed (FIFO queues simulated)."""
    t_local: np.ndarray      # (M,)
    t_uav: np.ndarray        # (M,) completion of the UAV branch incl. transmission and queue
    t_bs: np.ndarray         # (M,)
    t_total: np.ndarray      # (M,) T_m = max of the three branches
    queue_uav: np.ndarray    # (M,) FIFO waiting time at the UAV (eq. 21)
    queue_bs: np.ndarray     # (M,) FIFO waiting time at the BS (eq. 22)
    xi: np.ndarray           # (M,) max(0, T_m - T_max)
    success: np.ndarray      # (M,) bool, T_m <= T_max (only meaningful where size > 0)
    active: np.ndarray       # (M,) bool, size > 0
    e_compute: float         # J
    e_comm: float            # J
    e_flight: float          # J
    objective: float         # ω1 Σ T/Tmax + ω2 E + ω3 Σ ξ
    normalized_delay: float  # Σ T_m / T_max over active tasks
