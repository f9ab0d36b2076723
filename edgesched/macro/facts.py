"""Failed and surplus tasks of a slot, from the first LP's executed outcome (Algorithm 1:
"Identify failed_tasks and surplus_tasks based on T_comp"), with what a good action needs.

failed  = active task whose completion T_m exceeds its deadline T_max (slack ξ_m > 0);
surplus = task that finishes at least ``llm.surplus_slack_s`` before its deadline while one
          of its links holds more than one cell (a vehicle without a task that still holds
          cells finishes at t = 0 and counts as surplus: its cells are idle).
          ``llm.given_up_surplus``: a task the offloading stage gave up (``lp.objective =
          deadline``) sends nothing, so its cells are idle too; ``fallback`` (default) makes
          such tasks the surplus — and no longer failed targets — in the slots where no other
          task can give a cell (at overload these are the only spare cells, issue 24);
          ``always`` in every slot; ``never`` not.

Per link the facts carry two estimates, in cells of the time–frequency grid, assuming a
link's rate grows in proportion to its cells (eq. 5 with k_l cells, one gain per link):

* ``need`` (failed links) — cells to add so that the branch behind the link ends by the
  deadline: its upload u = D γ / R must shrink by the overrun e, so k' = ⌈k u / (u − e)⌉.
  A branch that is on time while the local part is late: cells for a rate ξ/T_max higher,
  so the LP can move that share of the task off the vehicle.  Capped at ``NEED_CAP``
  (also when the upload alone cannot absorb the overrun).
* ``give`` (surplus links) — cells the link can lose while its task stays on time: its
  upload may grow by the spare time s, k'' = ⌈k u / (u + s)⌉, give = k − max(1, k'');
  a link carrying no bits can give all but one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.core.types import G2A, LINK_NAMES, V2I

T_CAP_S = 99.99   # times shown in prompts are capped (an unserved branch may be infinite)
NEED_CAP = 9      # need / give are single digits (one token each in the prompt)
LOW_POWER_DB = 0.5   # a link this far below P_max has a low power: shown (pX) and offered an update
_BRANCH_COL = {V2I: 2, G2A: 1}     # OffloadSolution.gamma columns [local, UAV, BS]


@dataclass(frozen=True)
class LinkFact:
    link: int            # V2I / G2A
    n_cells: int         # cells of the time–frequency grid the link holds
    power_dbm: float
    t_branch_s: float    # completion of the branch behind the link (v2i → BS, g2a → UAV)
    need: int = 0        # failed task: cells to add (see the module doc)
    give: int = 0        # surplus task: cells it can spare and stay on time

    @property
    def name(self) -> str:
        return LINK_NAMES[self.link]


@dataclass(frozen=True)
class TaskFact:
    m: int               # position in the slot
    vehicle: int | str   # vehicle id
    size_mb: float
    t_s: float           # T_m
    deadline_s: float
    links: tuple[LinkFact, ...]

    @property
    def late_s(self) -> float:          # ξ_m
        return max(0.0, self.t_s - self.deadline_s)

    @property
    def spare_s(self) -> float:
        return max(0.0, self.deadline_s - self.t_s)


@dataclass(frozen=True)
class SlotFacts:
    slot: int
    failed: tuple[TaskFact, ...]     # listed (≤ max_listed), longest tail first
    surplus: tuple[TaskFact, ...]    # listed (≤ max_listed), most spare first, only links with give ≥ 1
    n_failed: int                    # before the listing cut
    n_surplus: int


def _t(x: float) -> float:
    x = float(x)
    return T_CAP_S if not np.isfinite(x) else float(min(max(x, 0.0), T_CAP_S))


def _times(x: np.ndarray) -> np.ndarray:
    """``_t`` of an array: capped to [0, T_CAP_S], non-finite → T_CAP_S (same floats as ``_t``)."""
    x = np.asarray(x, float)
    return np.where(np.isfinite(x), np.clip(x, 0.0, T_CAP_S), T_CAP_S)


def given_up_mask(inp: MacroInput) -> np.ndarray:
    """Active tasks the offloading stage gave up (sends nothing; False without such a stage)."""
    g = getattr(inp.lp, "given_up", None)
    if g is None:
        return np.zeros(np.asarray(inp.outcome.active).shape, bool)
    return np.asarray(g, bool) & np.asarray(inp.outcome.active, bool)


def failed_mask(inp: MacroInput, given_up_surplus: bool = False) -> np.ndarray:
    """Late active tasks (ξ > 0); ``given_up_surplus``: those given up excluded (they are surplus)."""
    out = inp.outcome
    t = np.nan_to_num(np.asarray(out.t_total, float), nan=np.inf)
    late = np.asarray(out.active, bool) & (t > np.asarray(inp.deadline_s, float))
    return late & ~given_up_mask(inp) if given_up_surplus else late


def surplus_mask(inp: MacroInput, slack_s: float, counts: np.ndarray | None = None,
                 given_up_surplus: bool = False) -> np.ndarray:
    out = inp.outcome
    t = np.nan_to_num(np.asarray(out.t_total, float), nan=np.inf, posinf=np.inf)
    t = np.where(np.asarray(out.active, bool), t, 0.0)
    counts = inp.alloc.counts() if counts is None else counts
    late = np.asarray(out.active, bool) & (t > np.asarray(inp.deadline_s, float))
    spare = ~late & (np.asarray(inp.deadline_s, float) - t >= slack_s)
    if given_up_surplus:
        spare = spare | given_up_mask(inp)
    return spare & (counts.max(axis=1) > 1)


def upload_s(inp: MacroInput, m: int, link: int) -> float:
    """D_m γ / R of the branch behind ``link`` (0 when the branch carries nothing)."""
    bits = float(inp.size_mb[m]) * 1e6 * float(inp.lp.gamma[m, _BRANCH_COL[link]])
    rate = float(inp.rates[m, link])
    if bits <= 0:
        return 0.0
    return bits / rate if rate > 0 else math.inf


def uploads_s(inp: MacroInput, idx: np.ndarray) -> np.ndarray:
    """(len(idx), 2) ``upload_s`` of the tasks ``idx``, both links (vectorised, same floats)."""
    gamma = np.asarray(inp.lp.gamma, float)[idx]
    size = np.asarray(inp.size_mb, float)[idx]
    rates = np.asarray(inp.rates, float)[idx]
    out = np.zeros((len(idx), 2))
    for link, col in _BRANCH_COL.items():
        bits = size * 1e6 * gamma[:, col]
        rate = rates[:, link]
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(rate > 0, bits / np.where(rate > 0, rate, 1.0), np.inf)
        out[:, link] = np.where(bits <= 0, 0.0, up)
    return out


def cells_needed(k: int, upload: float, overrun: float, late_share: float) -> int:
    """``need`` of one failed link (module doc)."""
    if k <= 0:
        return 2
    if overrun > 0:                      # this branch is late
        if not math.isfinite(upload) or upload <= overrun:
            return NEED_CAP
        return int(min(NEED_CAP, max(1, math.ceil(k * upload / (upload - overrun) - 1e-9) - k)))
    return int(min(NEED_CAP, max(1, math.ceil(k * late_share - 1e-9))))


def cells_to_give(k: int, upload: float, spare: float) -> int:
    """``give`` of one surplus link (module doc)."""
    if k <= 1:
        return 0
    if upload <= 0:
        return min(NEED_CAP, k - 1)
    if not math.isfinite(upload):
        return 0
    keep = max(1, math.ceil(k * upload / (upload + max(spare, 0.0)) - 1e-9))
    return int(min(NEED_CAP, max(0, k - keep)))


def gives(k: np.ndarray, upload: np.ndarray, spare: np.ndarray) -> np.ndarray:
    """``cells_to_give`` elementwise (integer array, same results)."""
    k = np.asarray(k, float)
    upload = np.asarray(upload, float)
    spare = np.maximum(np.asarray(spare, float), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        keep = np.maximum(1.0, np.ceil(k * upload / (upload + spare) - 1e-9))
    g = np.minimum(NEED_CAP, np.maximum(0.0, k - keep))
    g = np.where(np.isfinite(upload), g, 0.0)
    g = np.where(upload <= 0, np.minimum(NEED_CAP, k - 1), g)
    return np.where(k <= 1, 0, np.nan_to_num(g)).astype(np.int64)


def _vehicle(inp: MacroInput, m: int) -> int | str:
    v = inp.vehicle_ids[m]
    return v.item() if hasattr(v, "item") else v


def _task(inp: MacroInput, m: int, failed: bool, counts: np.ndarray | None = None) -> TaskFact:
    out = inp.outcome
    counts = inp.alloc.counts() if counts is None else counts
    branch_t = {V2I: out.t_bs, G2A: out.t_uav}
    deadline = float(inp.deadline_s[m])
    t = _t(out.t_total[m]) if out.active[m] else 0.0
    usable = [V2I] + ([G2A] if inp.links.assoc[m] >= 0 else [])
    links = []
    for l in usable:
        k = int(counts[m, l])
        tb = _t(branch_t[l][m])
        up = upload_s(inp, m, l)
        if failed:
            need = cells_needed(k, up, tb - deadline, (t - deadline) / deadline)
            links.append(LinkFact(l, k, float(inp.alloc.power_dbm[m, l]), tb, need=need))
        else:
            give = cells_to_give(k, up, deadline - t)
            if give >= 1:
                links.append(LinkFact(l, k, float(inp.alloc.power_dbm[m, l]), tb, give=give))
    return TaskFact(m, _vehicle(inp, m), float(inp.size_mb[m]), t, deadline, tuple(links))


def slot_facts(inp: MacroInput, cfg: Config) -> SlotFacts:
    """The failed and surplus tasks the macro stage works on, in a fixed order.

    Linear in the vehicles: the ranking keys (lateness; the cells each surplus link can give)
    are computed on arrays, and the per-link facts only for the ``llm.max_listed`` tasks of
    each list that are shown (the same facts and order as building every task, tested)."""
    k = max(0, int(cfg.llm.max_listed))
    counts = inp.alloc.counts()
    out = inp.outcome
    active = np.asarray(out.active, bool)
    deadline = np.asarray(inp.deadline_s, float)
    t = np.where(active, _times(out.t_total), 0.0)
    names = np.asarray(inp.vehicle_ids).astype(str)       # ties → vehicle id as text (as str(id) sorts)
    mode = str(cfg.llm.given_up_surplus)

    def givers(gu: bool) -> tuple[np.ndarray, np.ndarray]:
        sm = np.flatnonzero(surplus_mask(inp, cfg.llm.surplus_slack_s, counts, given_up_surplus=gu))
        if not len(sm):
            return sm, np.zeros(0, np.int64)
        g = gives(counts[sm], uploads_s(inp, sm), (deadline - t)[sm][:, None])
        g[np.asarray(inp.links.assoc)[sm] < 0, G2A] = 0              # no UAV: no g2a link
        total = np.where(g >= 1, g, 0).sum(axis=1)
        return sm[total > 0], total[total > 0]

    gu = mode == "always"
    keep, total = givers(gu)
    if mode == "fallback" and not len(keep) and given_up_mask(inp).any():
        gu = True                                   # no task can give a cell: the given-up ones' idle cells
        keep, total = givers(True)
    fm = np.flatnonzero(failed_mask(inp, gu))
    late = np.maximum(0.0, t - deadline)[fm]
    top_f = fm[np.lexsort((names[fm], -late))[:k]].tolist()
    failed = [_task(inp, m, True, counts) for m in top_f]
    n_surplus, surplus = 0, []
    if len(keep):
        spare = np.maximum(0.0, deadline - t)[keep]
        n_surplus = len(keep)
        top_s = keep[np.lexsort((names[keep], -spare, -total))[:k]].tolist()
        surplus = [_task(inp, m, False, counts) for m in top_s]
    return SlotFacts(int(inp.slot), tuple(failed), tuple(surplus), len(fm), n_surplus)
