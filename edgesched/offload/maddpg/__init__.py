"""MADDPG offloading baseline: ``policy`` (inference, the ``--offload maddpg`` stage) and
``learner`` (centralised-critic training)."""

from __future__ import annotations

from typing import Any


def make_stage(cfg: Any, **options: Any) -> Any:
    from edgesched.offload.maddpg.policy import MaddpgOffload

    return MaddpgOffload(cfg, **options)
