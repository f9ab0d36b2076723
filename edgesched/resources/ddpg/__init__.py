"""DDPG resources policy: ``features`` (the MDP's state), ``networks`` (actor, critic),
``policy`` (inference, the ``--resources ddpg`` stage), ``learner`` (Algorithm 1)."""

from __future__ import annotations

from typing import Any


def make_stage(cfg: Any, learn: bool = False, **options: Any) -> Any:
    """The ``ddpg`` stage: inference, or with ``learn=True`` online learning (``--learn``)."""
    if learn:
        from edgesched.resources.ddpg.learner import LearningDdpgResources

        return LearningDdpgResources(cfg, **options)
    from edgesched.resources.ddpg.policy import DdpgResources

    return DdpgResources(cfg, **options)
