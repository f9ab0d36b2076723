"""Execution of a slot's offloading decision: FIFO queues at every UAV and at the BS
(eqs. 21–22), the completion time T_m as the max of the three branches, the deadline slack
ξ and success (T_m ≤ T_max).  This is the "actual" outcome the LP's estimate Q̂ is compared
with; it is also where the previous iteration's queue delays come from."""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import BS, G2A, LOCAL, UAV, V2I, Outcome
from edgesched.model.energy import comm_energy, compute_energy, objective

EPS_GAMMA = 1e-9      # a share below this is treated as "not offloaded there"
EPS_TIME = 1e-9       # completion within this of the deadline counts as on time


def capacities_mb(cfg: Config) -> tuple[float, float]:
    """(BS, one UAV) compute capacity per slot in Mb: f Δt / c (eqs. 25–26)."""
    cp = cfg.compute
    per = cfg.fleet.slot_s / cp.cycles_per_bit * 1e-6
    return cp.f_bs_hz * per, cp.f_uav_hz * per


def fifo(arrival: np.ndarray, service: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FIFO single server, all tasks known: returns (finish, wait) in the input order.

    Tasks are served by arrival time (ties by input order).  With S the cumulative service
    time in that order, finish_k = S_k + max_{j ≤ k}(a_j − S_{j−1}), i.e. eq. (21):
    wait = max(T_ar, T_last) − T_ar.
    """
    order = np.argsort(arrival, kind="stable")
    a, p = arrival[order], service[order]
    s = np.cumsum(p)
    finish_sorted = s + np.maximum.accumulate(a - (s - p))
    start_sorted = finish_sorted - p
    finish = np.empty_like(finish_sorted)
    wait = np.empty_like(finish_sorted)
    finish[order] = finish_sorted
    wait[order] = start_sorted - a
    return finish, np.maximum(wait, 0.0)


def transmission_time(gamma_share: np.ndarray, bits: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """T^{V2I} / T^{G2A} = γ D / R; infinite if data must be sent over a link with no rate."""
    sent = gamma_share * bits
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(sent > 0, sent / np.where(rate > 0, rate, np.nan), 0.0)
    return np.where(np.isnan(t), np.inf, t)


def admitted(arrival: np.ndarray, bits: np.ndarray, capacity_bits: float) -> np.ndarray:
    """(n,) bool: the parts a node's queue takes, in arrival order (ties: input order), while
    the bits it has taken this slot stay within its capacity f Δt / c (eqs. 25–26); a part
    that would overflow the queue is dropped whole (later, smaller parts may still fit)."""
    room = float(capacity_bits) * (1.0 + 1e-9)
    finite = np.isfinite(arrival)
    if float(bits[finite].sum()) <= room:          # everything fits (the common case): no loop
        return finite.copy()
    order = np.argsort(arrival, kind="stable")
    keep = np.zeros(arrival.shape[0], bool)
    for i in order.tolist():
        if not np.isfinite(arrival[i]):
            continue
        if bits[i] <= room:
            keep[i] = True
            room -= bits[i]
    return keep


def _node(arrival: np.ndarray, bits: np.ndarray, f_hz: float, cycles: float, capacity_bits: float | None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(finish, wait, dropped) of the parts arriving at one node: admission (``admitted``),
    then a FIFO server at f over the admitted parts (eqs. 21–22).  Dropped parts never finish."""
    n = arrival.shape[0]
    keep = np.isfinite(arrival) if capacity_bits is None else admitted(arrival, bits, capacity_bits)
    if keep.all():                                 # the common case: every part admitted (the same numbers)
        f, w = fifo(arrival, bits * cycles / f_hz)
        return f, w, np.zeros(n, bool)
    fin, wait = np.full(n, np.inf), np.zeros(n)
    if keep.any():
        f, w = fifo(arrival[keep], bits[keep] * cycles / f_hz)
        fin[keep], wait[keep] = f, w
    return fin, wait, ~keep


def _fifo_rows(a: np.ndarray, p: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """``fifo``'s finish times for parts already sorted node by node (``sizes`` each, by arrival
    a, work p): the nodes are the rows of one zero-padded array, so the running sums and maxima
    run along each row in order — the same numbers as ``fifo`` node by node."""
    width = int(sizes.max())
    row = np.repeat(np.arange(sizes.size), sizes)
    col = np.arange(a.size) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    aa, pp = np.zeros((sizes.size, width)), np.zeros((sizes.size, width))
    aa[row, col], pp[row, col] = a, p
    s = np.cumsum(pp, axis=1)
    return (s + np.maximum.accumulate(aa - (s - pp), axis=1))[row, col]


def simulate(prob: OffloadProblem, gamma: np.ndarray, cfg: Config, given_up: np.ndarray | None = None) -> Outcome:
    """Execute ratios ``gamma`` (M, 3) = [γ^o, γ^u, γ^I] on the links of ``prob``.

    Each node (the BS, every UAV) admits the parts arriving at it within its per-slot capacity
    f Δt / c (``compute.overflow = drop``; ``queue``: no limit) and serves them FIFO.  A task with
    a dropped part, or a part that must travel over a link without rate, fails: its completion
    time counts as T_max + Δt (one slot late) in T_m, ξ and the objective.

    ``given_up`` (M,) bool: tasks the scheduler gave up on (``lp.objective = deadline``).  Whatever
    their γ, nothing of them is sent or computed (no queue, no capacity, no energy); they fail
    like a dropped task — T_m counts as T_max + Δt — and are flagged in ``Outcome.given_up``."""
    cp = cfg.compute
    bits, m = prob.bits, prob.bits.shape[0]
    active = bits > 0
    gave_up = np.zeros(m, bool) if given_up is None else (np.asarray(given_up, bool) & active)
    g = np.where(gamma > EPS_GAMMA, gamma, 0.0)
    if gave_up.any():
        g = np.where(gave_up[:, None], 0.0, g)
    drop_mode = cp.overflow == "drop"
    per_slot = cfg.fleet.slot_s / cp.cycles_per_bit

    t_local = g[:, LOCAL] * bits * cp.cycles_per_bit / cp.f_vehicle_hz          # T^o

    # Every node's parts in one array: the BS's (vehicle order), then each UAV's (by UAV, vehicle
    # order within it); arrival after the link's transmission, then admission and FIFO (eqs. 21–22).
    sent_u = g[:, UAV] > 0
    i_bs = np.flatnonzero(g[:, BS] > 0)
    i_u = np.flatnonzero(sent_u & (prob.assoc >= 0))
    i_u = i_u[np.argsort(prob.assoc[i_u], kind="stable")]
    n_bs = i_bs.size
    who = np.concatenate([i_bs, i_u])
    share = np.concatenate([g[i_bs, BS], g[i_u, UAV]])
    arr = transmission_time(share, bits[who], np.concatenate([prob.rates[i_bs, V2I], prob.rates[i_u, G2A]]))
    part_bits = share * bits[who]
    cuts = [0, n_bs] if n_bs else [0]
    cuts += (n_bs + np.flatnonzero(np.diff(prob.assoc[i_u])) + 1).tolist() + [n_bs + i_u.size] if i_u.size else []
    bounds = list(zip(cuts[:-1], cuts[1:]))
    f_node = [cp.f_bs_hz if s0 < n_bs else cp.f_uav_hz for s0, _ in bounds]
    fin, wait = np.empty(arr.size), np.empty(arr.size)
    lost_p = np.zeros(arr.size, bool)
    whole = bool(np.isfinite(arr).all())          # every part can be sent …
    if whole and drop_mode:                        # … and fits its node (``admitted``'s own test, node by node)
        whole = all(float(part_bits[s0:s1].sum()) <= float(f * per_slot) * (1.0 + 1e-9)
                    for (s0, s1), f in zip(bounds, f_node))
    if whole and arr.size:                         # every part admitted: all nodes' FIFO queues at once
        f_part = np.repeat(np.array(f_node), np.diff(cuts))
        node = np.repeat(np.arange(len(bounds)), np.diff(cuts))
        order = np.lexsort((arr, node))            # per node by arrival, ties by vehicle (stable)
        a_s, p_s = arr[order], (part_bits * cp.cycles_per_bit / f_part)[order]
        fin_s = _fifo_rows(a_s, p_s, np.diff(cuts))
        fin[order] = fin_s
        wait[order] = (fin_s - p_s) - a_s
        wait = np.maximum(wait, 0.0)
    else:
        for (s0, s1), f in zip(bounds, f_node):
            fin[s0:s1], wait[s0:s1], lost_p[s0:s1] = _node(arr[s0:s1], part_bits[s0:s1], f, cp.cycles_per_bit,
                                                           f * per_slot if drop_mode else None)
    t_bs, q_bs = np.zeros(m), np.zeros(m)
    t_uav, q_uav = np.zeros(m), np.zeros(m)
    dropped = np.zeros(m, bool)
    t_bs[i_bs], q_bs[i_bs] = fin[:n_bs], wait[:n_bs]
    t_uav[i_u], q_uav[i_u] = fin[n_bs:], wait[n_bs:]
    if not whole:
        dropped[i_bs] |= lost_p[:n_bs]
        dropped[i_u] |= lost_p[n_bs:]
    # A UAV share without an associated UAV cannot be executed.
    lost = sent_u & (prob.assoc < 0)
    t_uav[lost] = np.inf
    dropped |= lost

    t_total = np.maximum(np.maximum(t_local, t_uav), t_bs)
    t_total = np.where(active, t_total, 0.0)
    t_total[gave_up] = np.inf                      # never completed
    dropped |= gave_up
    dropped &= active
    dropped |= active & ~np.isfinite(t_total)
    success = active & ~dropped & (t_total <= prob.deadline_s + EPS_TIME)

    finite_rates = np.where(np.isfinite(prob.rates), prob.rates, 0.0)
    e_comp = float(compute_energy(g, bits, cfg).sum())
    e_comm = float(comm_energy(g, bits, finite_rates, prob.power_w).sum())
    t_for_obj = np.where(dropped, prob.deadline_s + cfg.fleet.slot_s, t_total)   # a failed task: one slot late
    obj, norm_delay, xi = objective(t_for_obj, prob.deadline_s, active, e_comp + e_comm + prob.e_flight, cfg)
    return Outcome(
        t_local=t_local, t_uav=t_uav, t_bs=t_bs, t_total=t_total, queue_uav=q_uav, queue_bs=q_bs,
        xi=xi, success=success, active=active, e_compute=e_comp, e_comm=e_comm, e_flight=prob.e_flight,
        objective=obj, normalized_delay=norm_delay, dropped=dropped, given_up=gave_up,
    )


def queue_delays(outcome: Outcome) -> np.ndarray:
    """(M, 2) actual FIFO waits in the link order of Q̂: [V2I → BS, G2A → UAV]."""
    return np.stack([outcome.queue_bs, outcome.queue_uav], axis=1)
