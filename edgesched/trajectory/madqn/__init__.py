"""MADQN trajectory baseline: ``policy`` (greedy inference, the ``--trajectory madqn``
stage) and ``learner`` (double DQN training)."""

from __future__ import annotations

from typing import Any


def make_stage(cfg: Any, **options: Any) -> Any:
    from edgesched.trajectory.madqn.policy import MadqnTrajectory

    return MadqnTrajectory(cfg, **options)


def make_fixed_altitude_stage(cfg: Any, **options: Any) -> Any:
    from edgesched.trajectory.madqn.policy import MadqnFixedAltitude

    return MadqnFixedAltitude(cfg, **options)
