"""The LLM's reply language: a numbered menu of candidate macro-actions, chosen by one token
each, and the rationale written after the decision.

The prompt's dynamic part lists at most ``llm.menu_size`` (≤ 9) candidate actions, numbered,
each with the facts that matter (``prompt.py``)::

    1 f1g2 s2g9          transfer: all the cells s2's g link can give (9) to f1's g link (needs 2)
    2 f2v3 s1v5
    3 f1g p17            power: f1's g link is at 17 dBm, raise it to P_max
    h +2                 historical feedback (the last llm.history_slots called slots)

``f1`` … are the failed tasks (latest first), ``s1`` … the surplus tasks (most to give
first), ``v`` / ``g`` their V2I / G2A links.  A reply::

    {"a":[1,3],"r":"f1g +9 from s2g: ends on time; f1g to 23 dBm: low power"}

The **decision** is the list ``[1,3]``: exactly ``min(llm.max_actions, K)`` distinct entry
numbers, one token each (digits are single tokens), so with jump-forward decoding (``,``
and ``]`` are forced) a decision costs one sampled token per action and one decode step
per action after the first — the choice of action *i* is read from the logits of the step
that evaluated action *i − 1* (the first from the prompt's).  ``pipeline.action_subsets``
then tries every proper subset of the plan, so choosing fewer would only remove candidates.

The **rationale** ℛ_CoT (``"r"``) is written after the decision, off the slot's critical
path: one clause per chosen entry, in order; the clause's facts (which failed link, how
many cells, from which surplus link, or the power) are forced by the grammar from the
entry, so they are always the entry's, and the model chooses the *reason* among those
true for it (``REASONS``: e.g. "ends on time" only when the source can give what the
link needs).  ``to_actions`` turns the chosen entries into the canonical actions of
``edgesched/schemas/macro_actions.json`` (vehicle ids, link names), which the checker
validates like any other.

The menu, the rows and both grammars are bounded by ``llm.menu_size`` and
``llm.max_actions``, whatever the number of vehicles.  Both GBNF texts (:func:`to_gbnf`)
and the jump-forward matcher (``jump.Cursor``) come from the same expressions, so they
cannot disagree.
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
DECISION_END = "]"
RATIONALE_KEY = ',"r":"'
END = '"}'
CLAUSE_SEP = "; "
MAX_MENU = 9                    # entry numbers are single digits (one token each)

# reasons a clause may give, and when each is true of an entry (``entry_reasons``)
ON_TIME, MOST_SPARE, LATEST, FEWEST, MORE, LOW_POWER = (
    "ends on time", "most spare", "latest task", "fewest cells", "needs cells", "low power")
REASONS = (ON_TIME, MOST_SPARE, LATEST, FEWEST, MORE, LOW_POWER)
REASON_PRIORITY = REASONS       # the few-shot writer states the first true one


@dataclass(frozen=True)
class Entry:
    """One candidate action of the menu."""
    key: str            # "s1v>f1g" (transfer) or "f1g" (power update)
    value: int          # transfer: cells moved (all the source link can give); power: dBm
    need: int           # cells the failed link needs (facts.py)
    give: int = 0       # transfer: cells the source link can give
    power: int = 0      # power: the link's current power, dBm (rounded)
    reasons: tuple[str, ...] = ()      # the reasons true of it (the rationale may state one)

    @property
    def transfer(self) -> bool:
        return ">" in self.key

    @property
    def target(self) -> str:
        """The failed link it helps ("f1g")."""
        return self.key.split(">")[-1]

    @property
    def source(self) -> str:
        """The surplus link a transfer takes from ("s2g"; "" for a power update)."""
        return self.key.split(">")[0] if self.transfer else ""

    def row(self, n: int) -> str:
        """Its line in the prompt: ``1 f1g2 s2g9`` (f1's g link needs 2 cells, s2's g link
        can give 9) / ``3 f1g p17`` — 10 and 8 tokens (no ``+``/``-``: one token each)."""
        if self.transfer:
            return f"{n} {self.target}{self.need} {self.source}{self.give}"
        return f"{n} {self.target} p{self.power}"

    def clause(self) -> str:
        """The facts part of its rationale clause (forced): ``f1g +9 from s2g: ``."""
        if self.transfer:
            return f"{self.target} +{self.value} from {self.source}: "
        return f"{self.target} to {self.value} dBm: "


@dataclass(frozen=True)
class Menu:
    """The candidate actions of a slot, numbered 1 … K in this order."""
    entries: tuple[Entry, ...]
    rows: dict[str, tuple[Any, int]]           # "f1" → (vehicle id, position m)
    n_actions: int                             # entries a decision chooses: min(max_actions, K)

    @property
    def keys(self) -> list[str]:
        return [e.key for e in self.entries]

    def entry(self, n: int) -> Entry:
        return self.entries[n - 1]


def power_level(current: float, p_min: float, p_max: float) -> int | None:
    """The dBm a power entry sets: P_max (integer), if it is at least LOW_POWER_DB above the
    current power; None for a link already at (or near) P_max."""
    v = int(p_max)
    return v if p_min <= v <= p_max and v >= current + LOW_POWER_DB else None


def entry_reasons(e: Entry, j: int, min_need: int, n_links: int, max_give: int) -> tuple[str, ...]:
    """The reasons true of entry ``e`` of failed task ``f{j}`` (in ``REASONS`` order)."""
    if not e.transfer:
        return (LOW_POWER,) + ((LATEST,) if j == 1 else ())
    out = []
    if e.give >= e.need and e.need < NEED_CAP:          # a need of NEED_CAP means "that many or more"
        out.append(ON_TIME)
    if e.give >= max_give:
        out.append(MOST_SPARE)
    if j == 1:
        out.append(LATEST)
    if n_links > 1 and e.need <= min_need:
        out.append(FEWEST)
    out.append(MORE)
    return tuple(out)


_RANKS = {
    # transfers of one failed task: (surplus index i, surplus link, failed link, need, give) → sort key
    "need_asc": lambda i, sl, fl, need, give: (0 if give >= need else 1, need, -give, i, sl, fl),
    "need_desc": lambda i, sl, fl, need, give: (-need, -give, i, sl, fl),
    "cover": lambda i, sl, fl, need, give: (-min(need, give), -need, -give, i, sl, fl),
}


def build_menu(facts: SlotFacts, cfg: Config, rank: str = "need_asc") -> Menu:
    """The slot's numbered candidate actions (at most ``llm.menu_size``, ≤ 9).

    Candidates: every (surplus link → failed link) transfer of all the cells the source can
    give, and P_max for every failed link with a low power.  Per failed task (latest first)
    they are ranked: transfers that cover the link's need first, then the smallest need, the
    largest give; its power update second.  The menu takes them round-robin over the failed
    tasks, first without reusing a surplus link, then with."""
    ch = cfg.channel
    k_max = max(0, min(MAX_MENU, int(cfg.llm.menu_size)))
    rows: dict[str, tuple[Any, int]] = {}
    for i, s in enumerate(facts.surplus, 1):
        rows[f"s{i}"] = (s.vehicle, s.m)
    for j, f in enumerate(facts.failed, 1):
        rows[f"f{j}"] = (f.vehicle, f.m)
    max_give = max((sl.give for s in facts.surplus for sl in s.links), default=0)
    groups: list[list[Entry]] = []
    for j, f in enumerate(facts.failed, 1):
        min_need = min((fl.need for fl in f.links), default=0)
        transfers: list[tuple[tuple, Entry]] = []
        powers: list[Entry] = []
        for fl in f.links:
            dst = f"f{j}{LINK_LETTER[fl.link]}"
            for i, s in enumerate(facts.surplus, 1):
                for sl in s.links:
                    e = Entry(f"s{i}{LINK_LETTER[sl.link]}>{dst}", int(sl.give), int(fl.need), int(sl.give))
                    e = _with_reasons(e, j, min_need, len(f.links), max_give)
                    transfers.append((_RANKS[rank](i, sl.link, fl.link, fl.need, sl.give), e))
            lv = power_level(fl.power_dbm, ch.p_min_dbm, ch.p_max_dbm)
            if lv is not None:
                e = Entry(dst, lv, int(fl.need), power=int(round(fl.power_dbm)))
                powers.append(_with_reasons(e, j, min_need, len(f.links), max_give))
        ranked = [e for _, e in sorted(transfers, key=lambda t: t[0])]
        groups.append(ranked[:1] + powers + ranked[1:])
    picked: list[Entry] = []
    used: set[str] = set()
    for reuse in (False, True):
        while len(picked) < k_max:
            added = False
            for cands in groups:
                e = next((e for e in cands if e not in picked and (reuse or not e.transfer or e.source not in used)), None)
                if e is not None and len(picked) < k_max:
                    picked.append(e)
                    used.add(e.source)
                    added = True
            if not added:
                break
    return Menu(tuple(picked), rows, min(max(0, int(cfg.llm.max_actions)), len(picked)))


def _with_reasons(e: Entry, j: int, min_need: int, n_links: int, max_give: int) -> Entry:
    return Entry(e.key, e.value, e.need, e.give, e.power, entry_reasons(e, j, min_need, n_links, max_give))


# ------------------------------------------------------------------ the languages
def _choices(avail: Sequence[int], r: int) -> J._Re:
    """``r`` distinct numbers of ``avail``, comma-separated, then the closing bracket."""
    if r <= 0:
        return J.lit(DECISION_END)
    return J.alt(*(J.seq(J.lit(str(d) + ("," if r > 1 else "")), _choices([x for x in avail if x != d], r - 1))
                   for d in avail))


def decision(menu: Menu) -> J._Re:
    """The decision: ``{"a":[`` then ``menu.n_actions`` distinct entry numbers, then ``]``."""
    return J.seq(J.lit(HEAD), _choices(range(1, len(menu.entries) + 1), menu.n_actions))


def rationale(menu: Menu, chosen: Sequence[int]) -> J._Re:
    """What follows the decision ``chosen``: ``,"r":"``, one clause per chosen entry (its
    facts forced, then one of its true reasons), ``"}``."""
    parts: list[J._Re] = [J.lit(RATIONALE_KEY)]
    for k, n in enumerate(chosen):
        e = menu.entry(n)
        if k:
            parts.append(J.lit(CLAUSE_SEP))
        parts.append(J.lit(e.clause()))
        parts.append(J.alt(*(J.lit(r) for r in e.reasons)))
    parts.append(J.lit(END))
    return J.seq(*parts)


def chosen_numbers(text: str) -> tuple[list[int], bool]:
    """(entry numbers written, decision closed) of a reply prefix (digits are whole numbers)."""
    if not text.startswith(HEAD):
        return [], False
    out: list[int] = []
    for ch in text[len(HEAD):]:
        if ch.isdigit():
            out.append(int(ch))
        elif ch == ",":
            continue
        else:
            return out, ch == DECISION_END
    return out, False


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


# ------------------------------------------------------------------ decoding constraints
class Constraint:
    """What the engine needs to decode one language: its grammar (GBNF) and the
    jump-forward cursor (``after`` never swaps them: both languages are exact)."""

    def __init__(self, menu: Menu, expr: J._Re | None = None) -> None:
        self.menu = menu
        self.expr = decision(menu) if expr is None else expr

    def start(self) -> tuple[str, J.Cursor]:
        return to_gbnf(self.expr), J.Cursor(self.expr)

    def after(self, text: str) -> tuple[str, J.Cursor] | None:
        return None


def rationale_constraint(menu: Menu, chosen: Sequence[int]) -> Constraint:
    """The constraint of the rationale after the decision ``chosen``."""
    return Constraint(menu, rationale(menu, chosen))


# ------------------------------------------------------------------ reply → actions
@dataclass(frozen=True)
class Reply:
    actions: list[dict[str, Any]]      # canonical (macro_actions.json), in reply order
    rationale: str                     # the text of "r" written so far
    complete: bool                     # the whole reply, rationale included, was written
    error: str | None = None           # not a valid reply prefix
    decided: bool = False              # every action of the decision was chosen
    chosen: tuple[int, ...] = ()       # the entry numbers


def to_actions(numbers: Sequence[int], menu: Menu) -> tuple[list[dict[str, Any]], list[int]]:
    """Canonical actions of chosen entry numbers; numbers outside the menu reported (never
    expected from a constrained reply, but a reply is checked, not trusted)."""
    out, bad = [], []
    for n in numbers:
        if not 1 <= int(n) <= len(menu.entries):
            bad.append(int(n))
            continue
        e = menu.entry(int(n))
        if e.transfer:
            src, dst = e.source, e.target
            out.append({"type": TRANSFER, "src_vehicle": menu.rows[src[:-1]][0], "src_link": LINK_NAMES[LETTER_LINK[src[-1]]],
                        "dst_vehicle": menu.rows[dst[:-1]][0], "dst_link": LINK_NAMES[LETTER_LINK[dst[-1]]],
                        "n_cells": int(e.value)})
        else:
            out.append({"type": POWER, "vehicle": menu.rows[e.target[:-1]][0], "link": LINK_NAMES[LETTER_LINK[e.target[-1]]],
                        "power_dbm": int(e.value)})
    return out, bad


def _walk(e: J._Re, text: str) -> tuple[J._Re, int]:
    """(what is left of ``e`` after ``text``, offset of the first character it rejects or -1)."""
    for i, ch in enumerate(text):
        e = J.deriv(e, ch)
        if e is J.FAIL:
            return e, i
    return e, -1


def parse(text: str, menu: Menu) -> Reply:
    """Actions and rationale of a reply that may have been cut by a budget: every chosen
    entry is kept; the rationale is what was written of it."""
    cut = text.find(DECISION_END, len(HEAD)) if text.startswith(HEAD) else -1
    head = text if cut < 0 else text[:cut + 1]
    e, bad_at = _walk(decision(menu), head)
    if bad_at >= 0 or (cut >= 0 and not J.nullable(e)):
        i = bad_at if bad_at >= 0 else cut
        nums, _ = chosen_numbers(text[:i])
        acts, _ = to_actions(nums, menu)
        return Reply(acts, "", False, f"not a valid reply at offset {i}: {text[max(0, i - 12):i + 1]!r}", False,
                     tuple(nums))
    nums, closed = chosen_numbers(head)
    acts, bad = to_actions(nums, menu)
    decided = closed or (menu.n_actions > 0 and len(nums) == menu.n_actions)
    rat, complete, err = "", False, None
    if closed:
        tail = text[cut + 1:]
        r, bad_r = _walk(rationale(menu, nums), tail)
        if bad_r >= 0:
            err = f"not a valid rationale at offset {cut + 1 + bad_r}: {tail[max(0, bad_r - 12):bad_r + 1]!r}"
        else:
            complete = J.nullable(r)
        body = tail[len(RATIONALE_KEY):] if tail.startswith(RATIONALE_KEY) else ""
        rat = body[:-len(END)] if complete else body
    if bad:
        err = f"unknown entries {bad}"
    return Reply(acts, rat, complete, err, decided, tuple(nums))


def dump(numbers: Sequence[int], reasons: Sequence[str], menu: Menu) -> str:
    """The whole reply text of chosen entries with one reason each (few-shot answers)."""
    body = ",".join(str(int(n)) for n in numbers)
    clauses = CLAUSE_SEP.join(menu.entry(int(n)).clause() + r for n, r in zip(numbers, reasons))
    return f"{HEAD}{body}{DECISION_END}{RATIONALE_KEY}{clauses}{END}"


def stated_reason(e: Entry) -> str:
    """The reason the few-shot writer states for ``e``: its first true one by ``REASON_PRIORITY``."""
    return next(r for r in REASON_PRIORITY if r in e.reasons)


def answer_numbers(answer: str) -> list[int]:
    """The entry numbers of a reply (few-shot answers are JSON)."""
    return [int(n) for n in json.loads(answer)["a"]]


_CLAUSE_RE = re.compile(r"^(?P<target>[fs]\d[vg]) (?:\+(?P<cells>\d+) from (?P<source>s\d[vg])|to (?P<dbm>-?\d+) dBm): (?P<reason>.+)$")


def clauses(rationale_text: str) -> list[dict[str, Any]]:
    """The clauses of a rationale, split into their parts (for ``edgesched explain``)."""
    out = []
    for part in filter(None, rationale_text.split(CLAUSE_SEP)):
        m = _CLAUSE_RE.match(part)
        out.append(m.groupdict() if m else {"text": part})
    return out
