"""Checkpoint files of the learned agents (agents/checkpoint.py): every problem with a file
is a one-line StageError naming it and what does not fit."""

import dataclasses

import pytest

from edgesched.core.config import Config
from edgesched.core.contracts import StageError
from edgesched.offload.maddpg import learner as maddpg_learner
from edgesched.offload.maddpg import policy as maddpg
from edgesched.resources.ddpg import learner as ddpg_learner
from edgesched.resources.ddpg import policy as ddpg
from edgesched.trajectory.madqn import learner as madqn_learner
from edgesched.trajectory.madqn import policy as madqn

CFG = Config()

# (kind, agent class, loader, a config change the checkpoint does not fit)
AGENTS = [
    ("DDPG", ddpg_learner.Ddpg, ddpg.load_actor,
     lambda c: dataclasses.replace(c, resources=dataclasses.replace(c.resources, hidden=32))),
    ("MADDPG", maddpg_learner.Maddpg, maddpg.load_actor,
     lambda c: dataclasses.replace(c, maddpg=dataclasses.replace(c.maddpg, hidden=32))),
    ("MADQN", madqn_learner.Madqn, madqn.load_qnet,
     lambda c: dataclasses.replace(c, madqn=dataclasses.replace(c.madqn, grid_cells=5))),
]


@pytest.mark.parametrize("kind,agent_cls,load,mismatch", AGENTS, ids=[a[0] for a in AGENTS])
def test_bad_checkpoints_are_one_line_stage_errors(tmp_path, kind, agent_cls, load, mismatch):
    with pytest.raises(StageError, match="not found") as e:
        load(CFG, tmp_path / "missing.pt")
    assert "missing.pt" in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(StageError, match=f"not a {kind} checkpoint"):
        load(CFG, tmp_path / "junk.pt")
    sha = agent_cls(CFG).save(tmp_path / "a.pt")
    assert len(sha) == 64
    load(CFG, tmp_path / "a.pt")                     # round trip
    with pytest.raises(StageError, match="does not match the configuration") as e:
        load(mismatch(CFG), tmp_path / "a.pt")
    assert "checkpoint" in str(e.value) and "!= config" in str(e.value)


@pytest.mark.parametrize("stage", [lambda p: madqn.MadqnTrajectory(CFG, checkpoint=p),
                                   lambda p: maddpg.MaddpgOffload(CFG, checkpoint=p)], ids=["madqn", "maddpg"])
def test_a_stage_with_a_missing_checkpoint_is_a_clean_error(tmp_path, stage):
    with pytest.raises(StageError, match="not found"):
        stage(str(tmp_path / "missing.pt"))
