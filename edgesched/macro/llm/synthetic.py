"""Small self-consistent ``MacroInput`` slots built directly from numpy arrays.

Used by the few-shot example generator (``make_examples``), the profiler and the tests:
they need slots with failed and surplus tasks without running the whole pipeline.
"""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput
from edgesched.core.types import Allocation, Links, OffloadSolution, Outcome
from edgesched.model.channels import link_rates


def synthetic_input(seed: int, cfg: Config | None = None, n_vehicles: int = 8, n_uavs: int = 2,
                    n_rb: int | None = None, slot: int = 0, id_base: int = 0) -> MacroInput:
    """A random slot with a few late tasks, a few early ones and uneven RB holdings."""
    cfg = cfg or Config()
    n_rb = int(cfg.channel.n_rb if n_rb is None else n_rb)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x51A7]))
    m = n_vehicles
    ids = id_base + np.sort(rng.choice(9 * m, size=m, replace=False)).astype(np.int64)
    size = rng.choice(np.array([0.0, 0.5, 1.0, 2.0]), size=m, p=[0.15, 0.25, 0.3, 0.3])
    deadline = np.full(m, cfg.tasks.deadline_s)
    assoc = np.where(rng.random(m) < 0.6, rng.integers(0, max(n_uavs, 1), m), -1).astype(np.int64)
    if n_uavs == 0:
        assoc[:] = -1
    alpha = np.zeros((n_uavs, m), bool)
    for v in range(m):
        if assoc[v] >= 0:
            alpha[assoc[v], v] = True
    gain = np.round(rng.normal(8.0, 6.0, size=(m, 2, n_rb)), 2)
    gain[assoc < 0, 1, :] = np.nan
    links = Links(alpha=alpha, assoc=assoc, gain_db=gain,
                  g2a_pathloss_db=np.where(assoc >= 0, rng.uniform(80, 100, m), np.nan),
                  v2i_pathloss_db=rng.uniform(90, 120, m))
    # uneven RB ownership: every usable link of an active vehicle gets a random weight
    usable = np.stack([np.ones(m, bool), assoc >= 0], axis=1)
    weight = rng.gamma(0.8, 1.0, size=(m, 2)) * usable * np.where(size > 0, 1.0, 0.3)[:, None]
    codes = np.flatnonzero(weight.reshape(-1) > 0)
    p = weight.reshape(-1)[codes] / weight.reshape(-1)[codes].sum()
    t_units = int(cfg.channel.rb_time_units)
    owner = rng.choice(codes, size=(n_rb, t_units), p=p).astype(np.int64)     # one owner per cell
    owner[rng.random((n_rb, t_units)) < 0.05] = -1
    cells = np.zeros((m, 2, n_rb), np.int64)
    for r in range(n_rb):
        for code in owner[r][owner[r] >= 0].tolist():
            cells[code // 2, code % 2, r] += 1
    power = np.round(rng.choice(np.array([cfg.channel.p_min_dbm, 10.0, 17.0, 20.0, cfg.channel.p_max_dbm]), size=(m, 2)), 1)
    alloc = Allocation(cells, power, t_units)
    rates = link_rates(cells, power, np.nan_to_num(gain, nan=-300.0), cfg.channel.rb_bandwidth_hz, t_units)
    # outcome: completion times drawn around the deadline, some late, some early
    active = size > 0
    gamma = rng.dirichlet(np.ones(3), size=m)
    gamma[:, 1] *= (assoc >= 0) & (rates[:, 1] > 0)     # UAV branch needs a g2a link with RBs
    gamma[:, 2] *= rates[:, 0] > 0                       # BS branch needs a v2i link with RBs
    gamma /= gamma.sum(axis=1, keepdims=True)
    t_local = np.round(gamma[:, 0] * size / 0.5 * rng.uniform(0.3, 0.9, m), 3)
    t_uav = np.where(gamma[:, 1] > 0, np.round(rng.uniform(0.1, 1.6, m), 3), 0.0)
    t_bs = np.where(gamma[:, 2] > 0, np.round(rng.uniform(0.1, 1.6, m), 3), 0.0)
    t_total = np.where(active, np.maximum.reduce([t_local, t_uav, t_bs]), 0.0)
    for arr in (t_local, t_uav, t_bs):
        arr[~active] = 0.0
    xi = np.maximum(0.0, t_total - deadline) * active
    success = active & (t_total <= deadline)
    outcome = Outcome(t_local=t_local, t_uav=t_uav, t_bs=t_bs, t_total=t_total,
                      queue_uav=np.zeros(m), queue_bs=np.zeros(m), xi=xi, success=success, active=active,
                      e_compute=1.0, e_comm=1.0, e_flight=100.0,
                      objective=float(np.sum(t_total / deadline) + 5.0 * xi.sum()),
                      normalized_delay=float(np.sum(t_total[active] / deadline[active])))
    lp = OffloadSolution(gamma=gamma, t_pred=t_total.copy(), xi_pred=xi.copy(), objective=outcome.objective)
    return MacroInput(slot=slot, vehicle_ids=ids, size_mb=size, deadline_s=deadline, links=links,
                      uav_ids=np.arange(n_uavs, dtype=np.int64), alloc=alloc, rates=rates, lp=lp, outcome=outcome)
