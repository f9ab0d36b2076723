"""The one protocol every learner offers to ``edgesched train`` (``edgesched.apps.train``).

A learner trains the policy of one stage (``stage_kind``: "trajectory", "resources" or
"offload").  It is built as ``Learner(cfg, seed)`` and offers:

* ``learning_stage(episode)``: the stage to put in the pipeline for a training episode
  (it explores, stores transitions and updates the networks as the pipeline runs);
* ``greedy_stage()``: the inference policy with the current weights (validation);
* ``training_choice(trajectory, macro)``: the pipeline stages of an episode;
* ``modules()``: the torch modules whose weights are snapshot, restored and counted;
* ``stats()``, ``describe()``, ``save(path, info) -> sha256``; optional ``episode_stats()``.

``LEARNERS`` maps ``--agent`` names to learner classes ("module:attribute"), so that torch
is imported only for the agent that is trained.
"""

from __future__ import annotations

from typing import Any, Protocol

from edgesched.core.contracts import StageChoice

LEARNERS: dict[str, str] = {
    "ddpg": "edgesched.resources.ddpg.learner:DdpgLearner",
    "madqn": "edgesched.trajectory.madqn.learner:MadqnLearner",
    "maddpg": "edgesched.offload.maddpg.learner:MaddpgLearner",
}


class Learner(Protocol):
    name: str
    stage_kind: str

    def learning_stage(self, episode: int) -> Any: ...

    def greedy_stage(self) -> Any: ...

    def training_choice(self, trajectory: str | None, macro: str | None) -> StageChoice: ...

    def modules(self) -> dict[str, Any]: ...

    def stats(self) -> dict[str, Any]: ...

    def describe(self) -> dict[str, Any]: ...

    def save(self, path: Any, info: dict[str, Any]) -> str: ...


class AlgoLearnerMixin:
    """``modules()`` and ``stats()`` of a learner whose actor-critic algorithm is ``self.algo``
    (with ``modules()``, ``last_losses`` = (critic, actor), ``updates`` and ``buffer``)."""

    algo: Any

    def modules(self) -> dict[str, Any]:
        return self.algo.modules()

    def stats(self) -> dict[str, Any]:
        lc, la = self.algo.last_losses
        return {"updates": self.algo.updates, "critic_loss": lc, "actor_loss": la, "buffer": len(self.algo.buffer)}
