"""The macro-action reply: its JSON Schema, the grammar built from it, and an incremental
parser that recovers every complete action from a reply cut by a budget.

Reply (``edgesched/schemas/macro_actions.json``)::

    {"actions": [{"type": "transfer_rb", "src_vehicle": 4, "src_link": "v2i",
                  "dst_vehicle": 17, "dst_link": "g2a", "n_cells": 2},
                 {"type": "update_power", "vehicle": 17, "link": "g2a", "power_dbm": 23}],
     "rationale": "…"}

Actions come first, so a reply cut after ``k`` complete action objects still yields them.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any, Sequence

from edgesched.core.config import Config

SCHEMA_FILE = "macro_actions.json"
TRANSFER, POWER = "transfer_rb", "update_power"
TRANSFER_FIELDS = ("type", "src_vehicle", "src_link", "dst_vehicle", "dst_link", "n_cells")
POWER_FIELDS = ("type", "vehicle", "link", "power_dbm")


@lru_cache(maxsize=1)
def _schema_text() -> str:
    return resources.files("edgesched.schemas").joinpath(SCHEMA_FILE).read_text(encoding="utf-8")


def base_schema() -> dict[str, Any]:
    """The schema file as a fresh dict."""
    return json.loads(_schema_text())


def reply_schema(cfg: Config, src_ids: Sequence[int] | None = None, dst_ids: Sequence[int] | None = None) -> dict[str, Any]:
    """The reply schema with ``[llm]`` limits applied.  With ids given, vehicle fields are
    narrowed to enums — transfer sources to the surplus vehicles ``src_ids``, transfer
    destinations and power updates to the failed vehicles ``dst_ids`` — and, with no
    surplus vehicle, transfers are left out.  Narrowing only steers the model: the
    checker validates every action anyway.  Key order is kept (``type`` first)."""
    s = base_schema()
    acts = s["properties"]["actions"]
    acts["maxItems"] = int(cfg.llm.max_actions)
    s["properties"]["rationale"]["maxLength"] = int(cfg.llm.rationale_max_chars)
    if src_ids is not None and dst_ids is not None and len(dst_ids) > 0:
        transfer, power = acts["items"]["oneOf"]
        src = sorted({int(v) for v in src_ids})
        dst = sorted({int(v) for v in dst_ids})
        transfer["properties"]["src_vehicle"] = {"enum": src}
        transfer["properties"]["dst_vehicle"] = {"enum": dst}
        power["properties"]["vehicle"] = {"enum": dst}
        acts["items"] = {"oneOf": [transfer, power]} if src else power
    return s


SPACE_RULE = 'space ::= " "?'       # llama_cpp's converter: an optional space after each token
COMPACT_SPACE_RULE = 'space ::= ""'


def grammar_from_schema(schema: dict[str, Any]) -> str:
    """GBNF text for llama.cpp, built by ``llama_cpp.LlamaGrammar.from_json_schema``, made
    compact: no optional spaces (the few-shot answers are compact JSON), so the keys and
    punctuation are forced exactly — what jump-forward decoding (``jump.py``) relies on."""
    from llama_cpp import LlamaGrammar

    g = LlamaGrammar.from_json_schema(json.dumps(schema), verbose=False)._grammar
    lines = g.split("\n")
    if SPACE_RULE not in lines:
        raise ValueError(f"llama_cpp's schema converter no longer writes {SPACE_RULE!r}")
    return "\n".join(COMPACT_SPACE_RULE if ln == SPACE_RULE else ln for ln in lines)


def dump_reply(actions: Sequence[dict[str, Any]], rationale: str) -> str:
    """Compact canonical JSON of a reply (few-shot answers, logs)."""
    return json.dumps({"actions": list(actions), "rationale": rationale}, separators=(",", ":"), ensure_ascii=False)


def canonical_action(a: dict[str, Any]) -> dict[str, Any]:
    """Fields in schema order (what the model is shown and expected to write)."""
    keys = TRANSFER_FIELDS if a.get("type") == TRANSFER else POWER_FIELDS
    return {k: a[k] for k in keys if k in a}


# ------------------------------------------------------------------ incremental parser
class _Incomplete(Exception):
    """The text ended inside a value."""


class ReplySyntaxError(ValueError):
    """The text is not a prefix of any JSON document."""


_WS = " \t\n\r"
_LITERALS = {"true": True, "false": False, "null": None, "NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


class _Scanner:
    def __init__(self, text: str) -> None:
        self.s = text
        self.n = len(text)

    def ws(self, i: int) -> int:
        while i < self.n and self.s[i] in _WS:
            i += 1
        return i

    def need(self, i: int) -> None:
        if i >= self.n:
            raise _Incomplete

    def value(self, i: int) -> tuple[Any, int]:
        i = self.ws(i)
        self.need(i)
        ch = self.s[i]
        if ch == "{":
            return self.obj(i)
        if ch == "[":
            return self.arr(i)
        if ch == '"':
            return self.string(i)
        if ch == "-" or ch.isdigit():
            if self.s.startswith("-I", i) or (i + 1 == self.n and ch == "-"):
                return self.literal(i)
            return self.number(i)
        return self.literal(i)

    def literal(self, i: int) -> tuple[Any, int]:
        rest = self.s[i:]
        for word, val in _LITERALS.items():
            if rest.startswith(word):
                return val, i + len(word)
            if word.startswith(rest):
                raise _Incomplete
        raise ReplySyntaxError(f"unexpected {self.s[i]!r} at {i}")

    def number(self, i: int) -> tuple[Any, int]:
        j = i
        if self.s[j] == "-":
            j += 1
        while j < self.n and (self.s[j].isdigit() or self.s[j] in ".eE+-"):
            j += 1
        if j >= self.n:
            raise _Incomplete            # a number at the very end may still grow
        tok = self.s[i:j]
        try:
            val: Any = json.loads(tok)
        except json.JSONDecodeError as exc:
            raise ReplySyntaxError(f"bad number {tok!r} at {i}") from exc
        return val, j

    def string(self, i: int) -> tuple[str, int]:
        j = i + 1
        while True:
            self.need(j)
            ch = self.s[j]
            if ch == "\\":
                self.need(j + 1)
                if self.s[j + 1] == "u":
                    self.need(j + 5)
                    j += 6
                else:
                    j += 2
                continue
            if ch == '"':
                try:
                    return json.loads(self.s[i:j + 1]), j + 1
                except json.JSONDecodeError as exc:
                    raise ReplySyntaxError(f"bad string at {i}") from exc
            j += 1

    def arr(self, i: int, sink: list | None = None) -> tuple[list, int]:
        out = [] if sink is None else sink
        i = self.ws(i + 1)
        self.need(i)
        if self.s[i] == "]":
            return out, i + 1
        while True:
            v, i = self.value(i)
            out.append(v)
            i = self.ws(i)
            self.need(i)
            if self.s[i] == ",":
                i += 1
                continue
            if self.s[i] == "]":
                return out, i + 1
            raise ReplySyntaxError(f"expected ',' or ']' at {i}")

    def obj(self, i: int) -> tuple[dict, int]:
        out: dict[str, Any] = {}
        i = self.ws(i + 1)
        self.need(i)
        if self.s[i] == "}":
            return out, i + 1
        while True:
            i = self.ws(i)
            self.need(i)
            if self.s[i] != '"':
                raise ReplySyntaxError(f"expected a key at {i}")
            k, i = self.string(i)
            i = self.ws(i)
            self.need(i)
            if self.s[i] != ":":
                raise ReplySyntaxError(f"expected ':' at {i}")
            v, i = self.value(i + 1)
            out[k] = v
            i = self.ws(i)
            self.need(i)
            if self.s[i] == ",":
                i += 1
                continue
            if self.s[i] == "}":
                return out, i + 1
            raise ReplySyntaxError(f"expected ',' or '}}' at {i}")


@dataclass(frozen=True)
class PartialReply:
    """What can be taken from a (possibly cut) reply."""
    actions: list[Any] = field(default_factory=list)   # every COMPLETE element of "actions"
    rationale: str | None = None                       # only once its string is complete
    complete: bool = False                             # the whole document parsed
    error: str | None = None                           # not a prefix of a valid reply


def parse_partial(text: str) -> PartialReply:
    """Complete action objects of a reply that may stop anywhere.

    For a complete document the result equals ``json.loads`` (last key wins); for a cut
    one, every element of ``actions`` whose closing bracket was reached is returned."""
    sc = _Scanner(text)
    i = sc.ws(0)
    if i >= sc.n:
        return PartialReply()
    if text[i] != "{":
        return PartialReply(error=f"reply is not a JSON object (starts with {text[i]!r})")
    actions: list[Any] = []
    seen_actions = False
    rationale: str | None = None
    try:
        i = sc.ws(i + 1)
        sc.need(i)
        if text[i] != "}":
            while True:
                i = sc.ws(i)
                sc.need(i)
                if text[i] != '"':
                    raise ReplySyntaxError(f"expected a key at {i}")
                key, i = sc.string(i)
                i = sc.ws(i)
                sc.need(i)
                if text[i] != ":":
                    raise ReplySyntaxError(f"expected ':' at {i}")
                i = sc.ws(i + 1)
                sc.need(i)
                if key == "actions":
                    seen_actions = True
                    if text[i] == "[":
                        actions = []
                        _, i = sc.arr(i, sink=actions)      # elements land in `actions` as they complete
                    else:
                        v, i = sc.value(i)
                        actions = v                          # not a list: reported below
                else:
                    v, i = sc.value(i)
                    if key == "rationale":
                        rationale = v if isinstance(v, str) else str(v)
                i = sc.ws(i)
                sc.need(i)
                if text[i] == ",":
                    i += 1
                    continue
                if text[i] == "}":
                    break
                raise ReplySyntaxError(f"expected ',' or '}}' at {i}")
        i = sc.ws(i + 1)
        if i < sc.n:
            return PartialReply(list(actions) if isinstance(actions, list) else [], rationale, False,
                                f"trailing text at {i}")
    except _Incomplete:
        return PartialReply(list(actions) if isinstance(actions, list) else [], rationale, False, None)
    except ReplySyntaxError as exc:
        return PartialReply(list(actions) if isinstance(actions, list) else [], rationale, False, str(exc))
    if seen_actions and not isinstance(actions, list):
        return PartialReply([], rationale, True, "'actions' is not a list")
    return PartialReply(copy.copy(actions), rationale, True, None)
