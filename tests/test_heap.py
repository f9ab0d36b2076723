"""pipeline.gc (edgesched/core/heap.py): the collector frozen after the warm-up, paused in
the slot, run after its publication — and Python's default left alone with ``auto``."""

from __future__ import annotations

import gc

import pytest

from edgesched.core import heap
from edgesched.core.config import ConfigError, load


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_between_slots_freezes_pauses_and_collects_after():
    assert gc.isenabled()
    try:
        heap.freeze("between_slots")
        assert gc.get_freeze_count() > 0                      # what was alive is never traversed again
        with heap.paused("between_slots"):
            assert not gc.isenabled()
            for _ in range(2000):                             # cyclic garbage made inside the slot stays
                _Cycle()
            assert any(isinstance(o, _Cycle) for o in gc.get_objects())
        assert gc.isenabled()
        ms = heap.collect("between_slots")
        assert ms >= 0.0
        assert not any(isinstance(o, _Cycle) for o in gc.get_objects())   # … until the collection after it
    finally:
        gc.unfreeze()
        gc.enable()


def test_paused_restores_the_collector_after_an_exception():
    with pytest.raises(RuntimeError):
        with heap.paused("between_slots"):
            raise RuntimeError("a failing slot")
    assert gc.isenabled()


def test_auto_leaves_pythons_collector_alone():
    n = gc.get_freeze_count()
    heap.freeze("auto")
    assert gc.get_freeze_count() == n
    with heap.paused("auto"):
        assert gc.isenabled()
    assert heap.collect("auto") == 0.0


def test_gc_mode_is_validated_and_not_hashed(tmp_path):
    from edgesched.core.config import config_hash
    assert load(None).pipeline.gc == "between_slots"
    f = tmp_path / "c.toml"
    f.write_text('[pipeline]\ngc = "sometimes"\n')
    with pytest.raises(ConfigError):
        load(str(f))
    f.write_text('[pipeline]\ngc = "auto"\n')
    assert config_hash(load(str(f))) == config_hash(load(None))     # an execution knob: same results
