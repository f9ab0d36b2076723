"""Task generation (paper §V): per-vehicle sizes from {0, 0.5, 1, 2} Mb whose sum is the
slot's configured total load, every task with the deadline T_max."""

from __future__ import annotations

import numpy as np

from edgesched.core.config import Config
from edgesched.core.types import Tasks


def draw_sizes(rng: np.random.Generator, n: int, load_mb: float, sizes: list[float]) -> np.ndarray:
    """Sizes drawn i.i.d. from ``sizes`` then moved one level at a time, on randomly chosen
    vehicles, until they sum exactly to ``load_mb`` (clipped to what ``n`` vehicles can hold)."""
    levels = np.asarray(sorted(sizes), float)
    target = float(np.clip(load_mb, 0.0, n * levels[-1]))
    idx = rng.integers(0, len(levels), size=n)
    total = levels[idx].sum()

    for _ in range(100 * n * len(levels)):
        gap = target - total
        if abs(gap) < 1e-9:
            break
        if gap > 0:
            cand = np.flatnonzero(idx < len(levels) - 1)
            i = int(rng.choice(cand))
            up = levels[idx[i] + 1] - levels[idx[i]]
            if up > gap + 1e-9:                        # overshoot: try a smaller step elsewhere
                small = cand[(levels[idx[cand] + 1] - levels[idx[cand]]) <= gap + 1e-9]
                if small.size == 0:
                    break
                i = int(rng.choice(small))
                up = levels[idx[i] + 1] - levels[idx[i]]
            idx[i] += 1
            total += up
        else:
            cand = np.flatnonzero(idx > 0)
            i = int(rng.choice(cand))
            down = levels[idx[i]] - levels[idx[i] - 1]
            if down > -gap + 1e-9:
                small = cand[(levels[idx[cand]] - levels[idx[cand] - 1]) <= -gap + 1e-9]
                if small.size == 0:
                    break
                i = int(rng.choice(small))
                down = levels[idx[i]] - levels[idx[i] - 1]
            idx[i] -= 1
            total -= down

    return levels[idx]


def generate(cfg: Config, rng: np.random.Generator, n: int, load_mb: float | None = None) -> Tasks:
    load = cfg.tasks.load_mb if load_mb is None else load_mb
    size = draw_sizes(rng, n, load, cfg.tasks.sizes_mb)
    return Tasks(size_mb=size, deadline_s=np.full(n, cfg.tasks.deadline_s))
