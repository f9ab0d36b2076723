"""The macro stage that changes nothing (``--macro none``)."""

from __future__ import annotations

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput, MacroResult


class NoMacro:
    name = "none"

    def __init__(self, cfg: Config, **_: object) -> None:
        self.cfg = cfg

    def adjust(self, inp: MacroInput) -> MacroResult:
        return MacroResult(alloc=inp.alloc, info={"called": False, "decided_by": "none"})
