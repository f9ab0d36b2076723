"""Python's cyclic garbage collector kept off the slot's critical path (``pipeline.gc``).

A full (generation-2) collection traverses every tracked object: after the stages are built
(torch, cvxpy, the LLM's bindings) that is ≈ 200 k objects, and a slot of 5,000 vehicles adds
≈ 100 k short-lived lists (records, cell lists) — measured 120–150 ms per full collection at
2,000–5,000 vehicles, once every one to three slots, inside the slot (benchmarks/scale.py).
Our slot's garbage is acyclic (reference counting frees it); so with ``pipeline.gc =
between_slots`` the daemon

* freezes what is alive once the stages are warm (``gc.freeze``: the permanent generation,
  never traversed again),
* runs each slot up to its publication with automatic collection off (:func:`paused`), and
* collects once after the publication (:func:`collect`, ≈ 5–10 ms at 5,000 vehicles:
  only what the slots left behind is traversed).

``auto`` leaves Python's collector as it is.
"""

from __future__ import annotations

import gc
import time
from contextlib import contextmanager
from typing import Iterator

MODES = ("between_slots", "auto")


def freeze(mode: str) -> None:
    """After the warm-up: everything alive now goes to the permanent generation."""
    if mode == "between_slots":
        gc.collect()
        gc.freeze()


@contextmanager
def paused(mode: str) -> Iterator[None]:
    """No automatic collection inside (the slot up to its publication)."""
    was = gc.isenabled()
    if mode == "between_slots" and was:
        gc.disable()
    try:
        yield
    finally:
        if mode == "between_slots" and was:
            gc.enable()


def collect(mode: str) -> float:
    """The collection after a slot's publication; its ms (0 when ``auto``)."""
    if mode != "between_slots":
        return 0.0
    t0 = time.perf_counter()
    gc.collect()
    return (time.perf_counter() - t0) * 1e3
