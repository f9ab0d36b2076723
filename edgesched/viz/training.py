"""Training curves of the learners (``edgesched train`` writes ``<checkpoint>.png``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np


def plot_curve(curve: Sequence[Any], path: Path, title: str) -> None:
    """Training curve, two panels.  Left: per-episode mean reward (−Ψ_drl, exploring policy)
    and its moving average over one pass through the training traces (traces of different
    load give very different rewards, so a shorter window only shows the load cycle).
    Right: the greedy policy's objective on the validation trace, on its own scale, where
    the learning shows (falling and levelling)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = np.array([r.episode for r in curve])
    rew = np.array([r.mean_reward for r in curve])
    evs = [(r.episode, r.eval_objective) for r in curve if r.eval_objective is not None]
    fig, axes = plt.subplots(1, 2 if evs else 1, figsize=(10 if evs else 7, 4), dpi=100, squeeze=False)
    ax = axes[0, 0]
    few = len(rew) < 8                       # few episodes: show the points, not an empty line
    ax.plot(ep, rew, color="tab:blue", alpha=0.8 if few else 0.35, lw=1, marker="o" if few else None, ms=4,
            label="episode mean reward")
    n_traces = len({r.trace for r in curve})
    w = n_traces if n_traces > 1 else max(1, min(20, len(rew) // 5))
    if len(rew) >= max(w, 8) and w > 1:
        ma = np.convolve(rew, np.ones(w) / w, mode="valid")
        ax.plot(ep[w - 1:], ma, color="tab:blue", lw=2,
                label=f"moving average ({w} = one pass over the traces)" if n_traces > 1 else f"moving average ({w})")
    ax.set_xlabel("episode")
    ax.set_ylabel("reward per slot")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if evs:
        e, v = zip(*evs)
        ax2 = axes[0, 1]
        ax2.plot(e, v, "o-", color="tab:orange", ms=3, label="validation objective (greedy policy)")
        ax2.set_xlabel("episode")
        ax2.set_ylabel("objective per slot (lower is better)")
        ax2.set_title("validation trace")
        ax2.grid(alpha=0.3)
        ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
