"""The LLM's reply language: a compact JSON form of the paper's macro-actions, one menu per
slot, and the grammar that admits exactly the valid, not-yet-proposed actions.

The prompt names the listed tasks by row labels (``f1`` … failed, ``s1`` … surplus) and
their links by one letter (``v`` = v2i, ``g`` = g2a).  A reply::

    {"a":[["s1v>f1g",3],["f1g",23]],"r":"f1 g late"}

holds a transfer_rb (3 cells from s1's v2i link to f1's g2a link) and an update_power
(f1's g2a link to 23 dBm), then the rationale ℛ_CoT.  ``to_actions`` turns it into the
canonical actions of ``edgesched/schemas/macro_actions.json`` (vehicle ids, link names),
which the deterministic checker validates like any other.

The language is built per slot from the facts (:class:`Menu`): a transfer key exists only
from a surplus link with cells to give to a failed task's link, its count is a digit
1 … 9, and a count above what the source can give is read as all it can give (the small
model writes 9 for "as many as possible" whatever the data say); a power key exists only
for a failed link below P_max.  The grammar forbids repeating an
action already proposed: after each complete action the decoder asks :func:`rest` for the
language of the remaining reply, in which the keys used so far no longer exist
(``Constraint.after``), and swaps llama.cpp's grammar sampler for one built from it.  Both
the GBNF text (:func:`to_gbnf`) and the jump-forward matcher (``jump.Cursor``) come from the
same expression, so they cannot disagree.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any, Sequence

from edgesched.core.config import Config
from edgesched.core.types import G2A, LINK_NAMES, V2I
from edgesched.macro.actions import POWER, TRANSFER
from edgesched.macro.facts import LOW_POWER_DB, NEED_CAP, SlotFacts
from edgesched.macro.llm import jump as J

LINK_LETTER = {V2I: "v", G2A: "g"}
LETTER_LINK = {v: k for k, v in LINK_LETTER.items()}
HEAD = '{"a":['
RATIONALE_KEY = '],"r":"'
RATIONALE_CHARS = "abcdefghijklmnopqrstuvwxyz0123456789 +-.>"
_ITEM_RE = re.compile(r'\["([^"]*)",(-?\d+)\]')


@dataclass(frozen=True)
class Menu:
    """The actions a slot's reply may hold: key → allowed values (n_cells or dBm)."""
    transfers: dict[str, tuple[int, ...]]      # "s1v>f1g" → (1 … NEED_CAP); more than give is clipped
    gives: dict[str, int]                      # "s1v>f1g" → cells the source can give
    powers: dict[str, tuple[int, ...]]         # "f1g" → dBm levels above the current power
    rows: dict[str, tuple[Any, int]]           # "f1" → (vehicle id, position m)
    max_actions: int
    rationale_chars: int

    @property
    def keys(self) -> list[str]:
        return [*self.transfers, *self.powers]

    def values(self, key: str) -> tuple[int, ...]:
        return self.transfers.get(key) or self.powers.get(key) or ()


def power_levels(current: float, p_min: float, p_max: float) -> tuple[int, ...]:
    """Integer dBm levels a power update may choose: P_max − 3 and P_max, at least
    LOW_POWER_DB above the current power (none for a link already at P_max)."""
    levels = sorted({int(p_max) - 3, int(p_max)})
    return tuple(v for v in levels if p_min <= v <= p_max and v >= current + LOW_POWER_DB)


def build_menu(facts: SlotFacts, cfg: Config) -> Menu:
    rows: dict[str, tuple[Any, int]] = {}
    transfers: dict[str, tuple[int, ...]] = {}
    gives: dict[str, int] = {}
    powers: dict[str, tuple[int, ...]] = {}
    for i, s in enumerate(facts.surplus, 1):
        rows[f"s{i}"] = (s.vehicle, s.m)
    for j, f in enumerate(facts.failed, 1):
        rows[f"f{j}"] = (f.vehicle, f.m)
    for i, s in enumerate(facts.surplus, 1):
        for sl in s.links:
            for j, f in enumerate(facts.failed, 1):
                for fl in f.links:
                    key = f"s{i}{LINK_LETTER[sl.link]}>f{j}{LINK_LETTER[fl.link]}"
                    transfers[key] = tuple(range(1, NEED_CAP + 1))
                    gives[key] = int(sl.give)
    for j, f in enumerate(facts.failed, 1):
        for fl in f.links:
            lv = power_levels(fl.power_dbm, cfg.channel.p_min_dbm, cfg.channel.p_max_dbm)
            if lv:
                powers[f"f{j}{LINK_LETTER[fl.link]}"] = lv
    return Menu(transfers, gives, powers, rows, int(cfg.llm.max_actions), int(cfg.llm.rationale_max_chars))


# ------------------------------------------------------------------ the language
def _item(menu: Menu, used: frozenset[str]) -> J._Re:
    alts = [J.seq(J.lit(f'["{k}",'), J.alt(*(J.lit(str(v)) for v in menu.values(k))), J.lit("]"))
            for k in menu.keys if k not in used]
    return J.alt(*alts)


def _tail(menu: Menu) -> J._Re:
    return J.seq(J.lit(RATIONALE_KEY), J.rep(J.Cls(RATIONALE_CHARS), 0, menu.rationale_chars), J.lit('"}'))


def _after_items(menu: Menu, used: frozenset[str], done: int) -> J._Re:
    """The reply after ``done`` complete actions (keys ``used``): the end of the list, or a
    comma and one more action (the rest of the list is rebuilt after it)."""
    end = _tail(menu)
    if done >= menu.max_actions:
        return end
    item = _item(menu, used)
    if item is J.FAIL:
        return end
    more = J.rep(J.seq(J.lit(","), _item(menu, frozenset())), 0, menu.max_actions - done - 1)
    return J.alt(end, J.seq(J.lit(","), item, more, end))


def document(menu: Menu) -> J._Re:
    """The whole reply (no action repeats within the first action; later ones are
    constrained by :func:`rest` as the reply is written)."""
    item = _item(menu, frozenset())
    if item is J.FAIL or menu.max_actions <= 0:
        return J.seq(J.lit(HEAD), _tail(menu))
    more = J.rep(J.seq(J.lit(","), item), 0, menu.max_actions - 1)
    return J.seq(J.lit(HEAD), J.opt(J.seq(item, more)), _tail(menu))


def completed_items(text: str) -> tuple[list[tuple[str, int]], int]:
    """(complete actions, end offset of the last one) of a reply prefix."""
    if not text.startswith(HEAD):
        return [], 0
    items, pos = [], len(HEAD)
    while True:
        m = _ITEM_RE.match(text, pos)
        if not m:
            break
        items.append((m.group(1), int(m.group(2))))
        pos = m.end()
        if text.startswith(",", pos) and _ITEM_RE.match(text, pos + 1):
            pos += 1
            continue
        break
    return items, pos


def rest(menu: Menu, text: str) -> J._Re | None:
    """The language of what may follow ``text`` with every key used in it excluded from the
    actions still to come (None: ``text`` is not a prefix of a valid reply)."""
    items, pos = completed_items(text)
    if not items:
        e: J._Re = document(menu)
        s = text
    else:
        e = _after_items(menu, frozenset(k for k, _ in items), len(items))
        s = text[pos:]
    for ch in s:
        e = J.deriv(e, ch)
        if e is J.FAIL:
            return None
    return e


# ------------------------------------------------------------------ GBNF
def _gbnf_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _gbnf_cls(chars: frozenset[str], neg: bool) -> str:
    body = "".join(("\\" + c) if c in "]\\^-[" else c for c in sorted(chars))
    return "[" + ("^" if neg else "") + body + "]"


def _gbnf(e: J._Re) -> str:
    if isinstance(e, J.Lit):
        return _gbnf_str(e.s)
    if isinstance(e, J.Cls):
        return _gbnf_cls(e.chars, e.neg)
    if isinstance(e, J.Seq):
        return f"{_gbnf(e.a)} {_gbnf(e.b)}"
    if isinstance(e, J.Alt):
        return "(" + " | ".join(_gbnf(a) for a in e.alts) + ")"
    if isinstance(e, J.Rep):
        hi = "" if e.hi is None else str(e.hi)
        return f"({_gbnf(e.node)}){{{e.lo},{hi}}}"
    if e is J.EPS:
        return '""'
    raise ValueError("the empty language has no grammar")


def to_gbnf(e: J._Re) -> str:
    """GBNF of expression ``e`` (one rule, ``root``)."""
    return f"root ::= {_gbnf(e)}\n"


# ------------------------------------------------------------------ decoding constraint
class Constraint:
    """What the engine needs to decode one slot's reply: the grammar (GBNF) and the
    jump-forward cursor of the language, rebuilt after each complete action."""

    def __init__(self, menu: Menu) -> None:
        self.menu = menu
        self._done = 0

    def start(self) -> tuple[str, J.Cursor]:
        self._done = 0
        e = document(self.menu)
        return to_gbnf(e), J.Cursor(e)

    def after(self, text: str) -> tuple[str, J.Cursor] | None:
        """A new (grammar, cursor) for the rest of the reply when ``text`` completed another
        action and more may follow; None otherwise (keep the current ones)."""
        items, pos = completed_items(text)
        if len(items) <= self._done:
            return None
        self._done = len(items)
        if len(items) >= self.menu.max_actions:
            return None                  # no action can follow: the current grammar is exact
        e = rest(self.menu, text)
        if e is None:
            return None
        return to_gbnf(e), J.Cursor(e)


# ------------------------------------------------------------------ reply → actions
@dataclass(frozen=True)
class Reply:
    actions: list[dict[str, Any]]      # canonical (macro_actions.json), in reply order
    rationale: str
    complete: bool                     # the whole document was written
    error: str | None = None           # not a valid reply prefix
    decided: bool = False              # the action list was closed (the rationale may be cut)


def to_actions(items: Sequence[tuple[str, int]], menu: Menu) -> tuple[list[dict[str, Any]], list[str]]:
    """Canonical actions of (key, value) pairs; unknown keys reported (never expected from
    a constrained reply, but a reply is checked, not trusted)."""
    out, bad = [], []
    for key, val in items:
        if ">" in key:
            src, dst = key.split(">", 1)
            if src[:-1] not in menu.rows or dst[:-1] not in menu.rows or src[-1:] not in LETTER_LINK or dst[-1:] not in LETTER_LINK:
                bad.append(key)
                continue
            n = min(int(val), menu.gives.get(key, int(val)))     # "9": as many as the source can give
            out.append({"type": TRANSFER, "src_vehicle": menu.rows[src[:-1]][0], "src_link": LINK_NAMES[LETTER_LINK[src[-1]]],
                        "dst_vehicle": menu.rows[dst[:-1]][0], "dst_link": LINK_NAMES[LETTER_LINK[dst[-1]]], "n_cells": n})
        else:
            if key[:-1] not in menu.rows or key[-1:] not in LETTER_LINK:
                bad.append(key)
                continue
            out.append({"type": POWER, "vehicle": menu.rows[key[:-1]][0], "link": LINK_NAMES[LETTER_LINK[key[-1]]],
                        "power_dbm": int(val)})
    return out, bad


def parse(text: str, menu: Menu) -> Reply:
    """Actions and rationale of a reply that may have been cut by a budget: every complete
    action is kept; the rationale is what was written of it."""
    e: J._Re = document(menu)
    for i, ch in enumerate(text):
        e = J.deriv(e, ch)
        if e is J.FAIL:
            items, _ = completed_items(text[:i])
            acts, _ = to_actions(items, menu)
            return Reply(acts, "", False, f"not a valid reply at offset {i}: {text[max(0, i - 12):i + 1]!r}", False)
    items, _ = completed_items(text)
    acts, bad = to_actions(items, menu)
    keys = [k for k, _ in items]
    if len(set(keys)) != len(keys):
        return Reply(acts, "", False, "an action is repeated", False)
    rat = ""
    j = text.find(RATIONALE_KEY)
    if j >= 0:
        rat = text[j + len(RATIONALE_KEY):]
        if rat.endswith('"}'):
            rat = rat[:-2]
    complete = J.nullable(e)
    return Reply(acts, rat, complete, f"unknown keys {bad}" if bad else None, decided=j >= 0)


def dump(items: Sequence[tuple[str, int]], rationale: str) -> str:
    """The compact reply text of (key, value) pairs (few-shot answers)."""
    body = ",".join(f"[{json.dumps(k)},{int(v)}]" for k, v in items)
    return f"{HEAD}{body}{RATIONALE_KEY}{rationale}\"}}"
