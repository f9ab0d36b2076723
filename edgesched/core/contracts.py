"""Stage contracts: the typed input of every stage, the Protocol each policy implements,
the stage choice and the error a stage raises when it cannot be built.

A slot runs  trajectory → links → resources → LP → macro → LP → assignments
(`edgesched/pipeline.py`).  Each pluggable stage is an object with a ``name`` and one
method taking a narrow, typed input:

    TrajectoryPolicy.plan(TrajectoryInput) -> TrajectoryResult
    ResourcePolicy.allocate(ResourceInput) -> Allocation
    OffloadPolicy.solve(OffloadProblem, q_hat) -> OffloadSolution
    MacroPolicy.adjust(MacroInput) -> MacroResult

Each stage package (``edgesched.trajectory.hover``, ``resources``, ``offload``, ``macro``) keeps
a ``registry.POLICIES`` of ``"module:attribute"`` strings, so that a stage's heavy imports
(torch, llama.cpp, cvxpy) happen only when that stage is chosen; ``build`` calls the factory
as ``factory(cfg, **options)``.  This module imports nothing above ``edgesched.core``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from edgesched.core.config import Config
from edgesched.core.types import Allocation, Links, OffloadSolution, Outcome, TrajectoryResult


# ---------------------------------------------------------------- trajectory
@dataclass(frozen=True)
class TrajectoryInput:
    slot: int
    uav_ids: np.ndarray        # (U,)
    uav_pos: np.ndarray        # (U, 3) positions at the end of the previous slot
    vehicle_ids: np.ndarray    # (M,)
    vehicle_pos: np.ndarray    # (M, 2)
    size_mb: np.ndarray        # (M,) task load D_j of this slot


class TrajectoryPolicy(Protocol):
    name: str

    def plan(self, inp: TrajectoryInput) -> TrajectoryResult: ...


# ---------------------------------------------------------------- resources
@dataclass(frozen=True)
class ResourceInput:
    slot: int
    size_mb: np.ndarray        # (M,)
    links: Links
    uav_pos: np.ndarray        # (U, 3)


class ResourcePolicy(Protocol):
    name: str

    def allocate(self, inp: ResourceInput) -> Allocation: ...


# ---------------------------------------------------------------- offloading
@dataclass(frozen=True)
class OffloadProblem:
    """Everything the offloading LP needs once links and resources are fixed."""
    bits: np.ndarray           # (M,) D_m in bits
    deadline_s: np.ndarray     # (M,) T_max
    rates: np.ndarray          # (M, 2) achievable rate of V2I / G2A in bit/s (0: unusable)
    power_w: np.ndarray        # (M, 2) transmit power of each link, W
    assoc: np.ndarray          # (M,) UAV index or -1
    n_uavs: int
    e_flight: float            # J, flight energy of the slot (a constant in the LP)


class OffloadPolicy(Protocol):
    name: str

    def solve(self, prob: OffloadProblem, q_hat: np.ndarray, warm: OffloadSolution | None = None) -> OffloadSolution:
        """``q_hat`` (M, 2): estimated queue delay Q̂ at the node behind each link —
        column V2I = the BS, column G2A = the vehicle's UAV (eq. queuing_est); ``warm``: the
        slot's previous solution (the LP's fifo mode starts from its service order)."""
        ...


# ---------------------------------------------------------------- macro
@dataclass(frozen=True)
class MacroInput:
    slot: int
    vehicle_ids: np.ndarray    # (M,)
    size_mb: np.ndarray        # (M,)
    deadline_s: np.ndarray     # (M,)
    links: Links
    uav_ids: np.ndarray        # (U,)
    alloc: Allocation          # the resources stage's allocation
    rates: np.ndarray          # (M, 2) bit/s under ``alloc``
    lp: OffloadSolution        # first LP
    outcome: Outcome           # first LP executed (FIFO simulated): t_total, success …
    deadline: float | None = None   # serve: monotonic time by which the stage must have answered


@dataclass(frozen=True)
class MacroResult:
    alloc: Allocation
    actions: list[dict] = field(default_factory=list)     # accepted and applied
    rejected: list[dict] = field(default_factory=list)    # {"action": …, "reason": …}
    rationale: str = ""
    info: dict[str, Any] = field(default_factory=dict)    # deterministic facts only (tokens, counts)
    timings_ms: dict[str, float] = field(default_factory=dict)  # wall-clock, kept out of assignments


@dataclass(frozen=True)
class MacroFeedback:
    """What became of a slot's adjustment (the paper's "historical feedback"): given to a
    macro stage that has an ``observe`` method, after the final ratios were chosen."""
    slot: int
    changed: bool       # the stage changed the allocation
    kept: bool          # the final ratios are those of the adjusted allocation
    gain: float         # objective without the macro stage − final objective
    base: float         # objective without the macro stage


class MacroPolicy(Protocol):
    name: str

    def adjust(self, inp: MacroInput) -> MacroResult: ...


class StageError(RuntimeError):
    """A stage that cannot be built (unknown name, missing checkpoint or model …)."""


def load_factory(registry: dict[str, str], name: str, kind: str) -> Callable[..., Any]:
    if name not in registry:
        raise StageError(f"unknown {kind} stage {name!r}; choose one of: {', '.join(sorted(registry))}")
    mod, attr = registry[name].split(":")
    try:
        return getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as exc:
        raise StageError(f"{kind} stage {name!r} is not available: {exc}") from exc


def build(registry: dict[str, str], kind: str, name: str, cfg: Config, **options: Any) -> Any:
    """Build the stage ``name`` of ``kind`` from its registry (``factory(cfg, **options)``)."""
    return load_factory(registry, name, kind)(cfg, **options)


@dataclass(frozen=True)
class StageChoice:
    """The policy chosen for each of the four stages of a slot (CLI names)."""
    trajectory: str = "hover"
    resources: str = "static"
    offload: str = "lp"
    macro: str = "none"

    def as_dict(self) -> dict[str, str]:
        return {"trajectory": self.trajectory, "resources": self.resources, "offload": self.offload, "macro": self.macro}
