"""Queue-delay estimate Q̂ of eq. (queuing_est).

    Q̂^k_m = Q̄^k(D_m)        at iteration 0: the mean of the historical FIFO waits at node k
                             of tasks with load D_m (bucketed by size),
          = Q^k_{m, prev}    at iteration i > 0: the actual FIFO wait of the previous
                             iteration's solution; where the task did not use node k, the
                             node's backlog when the task would arrive there (not 0).

Nodes are the BS and each UAV (by index).  History is a bounded window per (node, bucket),
fed with the executed outcome of every slot, so the estimate adapts to the load.
"""

from __future__ import annotations

from collections import defaultdict, deque

import numpy as np

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.core.types import BS, G2A, UAV, V2I, Outcome
from edgesched.model.queues import EPS_GAMMA, queue_delays

BS_NODE = -1


def backlog_at(arrival: np.ndarray, finish: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(len(t),) max(t_i, the latest finish of the parts that arrived by t_i): when a part
    arriving at t_i would start at a FIFO node (sorted arrivals, running max, one search)."""
    order = np.argsort(arrival, kind="stable")
    a = arrival[order]
    run = np.maximum.accumulate(finish[order])
    k = np.searchsorted(a, t, side="right")                 # parts with a_j <= t_i
    busy = np.where(k > 0, run[np.maximum(k - 1, 0)], -np.inf)
    return np.maximum(busy, t)


class QueueEstimator:
    def __init__(self, cfg: Config) -> None:
        self.levels = np.asarray(sorted(cfg.tasks.sizes_mb), float)
        self.window = cfg.lp.history_window
        self._hist: dict[tuple[int, int], deque] = defaultdict(lambda: deque(maxlen=self.window))

    def bucket(self, size_mb: np.ndarray) -> np.ndarray:
        return np.argmin(np.abs(np.asarray(size_mb, float)[:, None] - self.levels[None, :]), axis=1)

    def _mean(self, node: int, b: int) -> float:
        h = self._hist.get((node, b))
        return float(np.mean(h)) if h else 0.0

    def initial(self, size_mb: np.ndarray, assoc: np.ndarray) -> np.ndarray:
        """(M, 2) Q̄ in link order [V2I → BS, G2A → UAV] (iteration 0).  One mean per
        (node, bucket) of the history, looked up for every vehicle."""
        b = self.bucket(size_mb)
        assoc = np.asarray(assoc)
        q = np.zeros((len(size_mb), 2))
        nb = len(self.levels)
        q[:, V2I] = np.array([self._mean(BS_NODE, k) for k in range(nb)])[b] if len(b) else 0.0
        has = np.flatnonzero(assoc >= 0)
        if has.size:
            nodes = np.unique(assoc[has])
            table = np.array([[self._mean(int(u), k) for k in range(nb)] for u in nodes.tolist()])
            q[has, G2A] = table[np.searchsorted(nodes, assoc[has]), b[has]]
        return q

    @staticmethod
    def previous(outcome: Outcome, prob: OffloadProblem, gamma: np.ndarray) -> np.ndarray:
        """(M, 2) Q_prev of the previous iteration (iteration > 0): the actual FIFO wait where
        the task used the node; where it did not, the wait a part of it would have met there —
        the node's backlog at the time its whole task would arrive (not 0: the node is busy)."""
        q = queue_delays(outcome).copy()
        bits = prob.bits
        for col, branch, finish, node_of in ((V2I, BS, outcome.t_bs, np.zeros_like(prob.assoc)),
                                             (G2A, UAV, outcome.t_uav, prob.assoc)):
            rate = prob.rates[:, col]
            usable = (bits > 0) & (rate > 0) & (node_of >= 0)
            used = usable & (gamma[:, branch] > EPS_GAMMA) & np.isfinite(finish)
            arr = np.divide(gamma[:, branch] * bits, rate, out=np.zeros_like(bits), where=rate > 0)
            for k in np.unique(node_of[usable]):
                mine = used & (node_of == k)
                free = np.flatnonzero(usable & ~used & (node_of == k))
                if free.size == 0 or not mine.any():
                    continue
                t = bits[free] / rate[free]                       # the whole task's arrival there
                q[free, col] = np.maximum(0.0, backlog_at(arr[mine], finish[mine], t) - t)
        return q

    def record(self, size_mb: np.ndarray, assoc: np.ndarray, gamma: np.ndarray, outcome: Outcome) -> None:
        """Add the executed waits of the tasks that used each node to the history."""
        b = self.bucket(size_mb)
        for m in np.flatnonzero((gamma[:, BS] > EPS_GAMMA) & (size_mb > 0)):
            self._hist[(BS_NODE, int(b[m]))].append(float(outcome.queue_bs[m]))
        for m in np.flatnonzero((gamma[:, UAV] > EPS_GAMMA) & (assoc >= 0) & (size_mb > 0)):
            self._hist[(int(assoc[m]), int(b[m]))].append(float(outcome.queue_uav[m]))

    def state(self) -> dict:
        """The history as plain JSON values (the daemon's checkpoint)."""
        return {"window": int(self.window),
                "history": [[int(n), int(b), [float(x) for x in h]] for (n, b), h in sorted(self._hist.items()) if h]}

    def load_state(self, d: dict) -> None:
        """Restore :meth:`state` (ValueError, nothing changed, when it is not one of this config)."""
        if d["window"] != self.window:
            raise ValueError(f"queue history window {d['window']!r} is not lp.history_window = {self.window}")
        hist: dict[tuple[int, int], deque] = defaultdict(lambda: deque(maxlen=self.window))
        for node, b, xs in d["history"]:
            if type(node) is not int or type(b) is not int or not (node == BS_NODE or node >= 0) \
                    or not 0 <= b < len(self.levels) or not isinstance(xs, list) or len(xs) > self.window:
                raise ValueError(f"queue history: bad entry for node {node!r}, bucket {b!r}")
            vals = [float(x) for x in xs]
            if not all(np.isfinite(vals)) or any(v < 0 for v in vals):
                raise ValueError(f"queue history: non-finite or negative wait at node {node}, bucket {b}")
            hist[(node, b)].extend(vals)
        self._hist = hist

    def snapshot(self) -> dict[str, float]:
        """Current means, for logs and tests: {"bs/1.0": 0.02, "uav2/0.5": …}."""
        out = {}
        for (node, b), h in sorted(self._hist.items()):
            name = "bs" if node == BS_NODE else f"uav{node}"
            out[f"{name}/{self.levels[b]:g}"] = float(np.mean(h)) if h else 0.0
        return out
