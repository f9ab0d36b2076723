"""Few-shot examples P_eg from real generated slots (``edgesched llm-examples``).

The paper writes its examples offline with a large model.  Here a *teacher* writes them: a
search within the LLM's own reply language (``macro/llm/reply.py``) that, for a slot, tries
the menu's actions one at a time (n_cells ∈ {1, the destination's need, all the source can
give}; every power level), keeps the one that lowers the executed objective most (LP on the
adjusted allocation, FIFO queues simulated) and repeats up to ``llm.max_actions`` times.

The slots come from a trace generated with a training seed (``llm.example_seed``, load
``llm.example_load_mb``; never an evaluation seed and never the bundled traces) played
through the default pipeline (SOCP, DDPG, LP) with the teacher as its macro stage, so the
examples show the regime the LLM meets.  Examples are chosen to cover the kinds of answer
(transfer and power, two transfers, one action, none) — the first slot of each kind in
trace order with at most ``MAX_ROWS`` rows — and written with their provenance.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from edgesched.core.config import Config
from edgesched.core.contracts import MacroFeedback, MacroInput, MacroResult, StageChoice
from edgesched.io.generate import generate_trace
from edgesched.io.schemas import InputError
from edgesched.io.trace import iter_slots
from edgesched.macro.checker import check
from edgesched.macro.facts import SlotFacts, slot_facts
from edgesched.macro.llm.prompt import LETTER, Example, PromptSet, format_examples
from edgesched.macro.llm.reply import Menu, build_menu, dump, to_actions
from edgesched.macro.llm.stage import gain_percent
from edgesched.offload.lp import LpOffload, score_allocation
from edgesched.pipeline import Pipeline

MAX_ROWS = 7        # an example shows at most this many data rows (3 failed, 3 surplus, history)
KINDS = ("transfer+power", "two transfers", "one action", "none")


def _candidates(menu: Menu, key: str, need: dict[str, int]) -> list[int]:
    vals = menu.values(key)
    if ">" not in key:
        return list(vals)
    want = {vals[0], vals[-1]}
    n = need.get(key.split(">")[1])
    if n is not None:
        want.add(min(max(n, vals[0]), vals[-1]))
    return sorted(want)


def teach(inp: MacroInput, menu: Menu, cfg: Config, lp: LpOffload,
          needs: dict[str, int]) -> tuple[list[tuple[str, int]], float, float, int]:
    """(items, objective before, after, evaluations) of the greedy search in the menu."""
    base, _ = score_allocation(inp, inp.alloc, cfg, lp)
    best_obj, items, evals = base, [], 1
    for _ in range(menu.max_actions):
        used = {k for k, _ in items}
        step = None
        for key in menu.keys:
            if key in used:
                continue
            for v in _candidates(menu, key, needs):
                acts, _ = to_actions([*items, (key, v)], menu)
                res = check(acts, inp, cfg)
                if res.rejected:
                    continue
                obj, _ = score_allocation(inp, res.alloc, cfg, lp)
                evals += 1
                if obj < best_obj - 1e-9 and (step is None or obj < step[0] - 1e-12):
                    step = (obj, key, v)
        if step is None:
            break
        best_obj = step[0]
        items.append((step[1], step[2]))
    return items, base, best_obj, evals


def pattern_answer(facts: SlotFacts, menu: Menu) -> list[tuple[str, int]]:
    """The answer pattern the examples teach (``llm.example_writer = pattern``): for each
    failed task, latest first, all the cells of the unused surplus link that can give the most
    go to the task's link that needs the most; then the low power of a failed link, if any."""
    items: list[tuple[str, int]] = []
    used: set[tuple[int, int]] = set()
    for j, f in enumerate(facts.failed, 1):
        free = [(i, sl) for i, s in enumerate(facts.surplus, 1) for sl in s.links if (i, sl.link) not in used]
        if not free or not f.links:
            break
        i, sl = max(free, key=lambda c: (c[1].give, -c[0]))
        fl = max(f.links, key=lambda l: (l.need, -l.link))
        key = f"s{i}{LETTER[sl.link]}>f{j}{LETTER[fl.link]}"
        if key in menu.transfers:
            used.add((i, sl.link))
            items.append((key, sl.give))
    for key, levels in menu.powers.items():
        items.append((key, levels[-1]))
        break
    return items[:menu.max_actions]


def rationale(items: Sequence[tuple[str, int]], limit: int) -> str:
    """A short reason naming the first action's target: ``f1v +9`` / ``f1g low``."""
    if not items:
        return "none"[:limit]
    key, v = items[0]
    if ">" in key:
        return f"{key.split('>')[1]} +{v}"[:limit]
    return f"{key} low"[:limit]


def kind(items: Sequence[tuple[str, int]]) -> str:
    t = sum(1 for k, _ in items if ">" in k)
    p = len(items) - t
    if t and p:
        return "transfer+power"
    if t >= 2:
        return "two transfers"
    return "one action" if items else "none"


@dataclass
class Shot:
    slot: int
    data: str
    answer: str
    kind: str
    gain: float
    rows: int
    base: float = 0.0       # objective before the teacher's answer

    @property
    def rel_gain(self) -> float:
        return self.gain / self.base if self.base > 0 else 0.0


class TeacherMacro:
    """A macro stage that answers every called slot with the teacher and records the
    (data, answer) pair; it applies its answer, so the trace plays on as with a macro."""

    name = "teacher"

    def __init__(self, cfg: Config, prompts: PromptSet) -> None:
        self.cfg = cfg
        self.prompts = prompts
        self.lp = LpOffload(cfg)
        self.history: deque[int] = deque(maxlen=max(0, int(cfg.llm.history_slots)))
        self.shots: list[Shot] = []
        self._called: int | None = None
        self.evaluations = 0

    def adjust(self, inp: MacroInput) -> MacroResult:
        facts = slot_facts(inp, self.cfg)
        if not facts.failed:
            return MacroResult(alloc=inp.alloc, info={"called": False})
        menu = build_menu(facts, self.cfg)
        if not menu.keys:
            return MacroResult(alloc=inp.alloc, info={"called": False})
        needs = {f"f{j}{'vg'[lf.link]}": lf.need for j, f in enumerate(facts.failed, 1) for lf in f.links}
        if self.cfg.llm.example_writer == "pattern":
            items = pattern_answer(facts, menu)
            before, _ = score_allocation(inp, inp.alloc, self.cfg, self.lp)
            acts, _ = to_actions(items, menu)
            after, _ = score_allocation(inp, check(acts, inp, self.cfg).alloc, self.cfg, self.lp)
            evals = 2
        else:
            items, before, after, evals = teach(inp, menu, self.cfg, self.lp, needs)
        self.evaluations += evals
        data = self.prompts.data_text(facts, self.cfg.channel.p_max_dbm, list(self.history))
        answer = dump(items, rationale(items, int(self.cfg.llm.rationale_max_chars)))
        self.shots.append(Shot(int(inp.slot), data, answer, kind(items), before - after, data.count("\n") + 1, before))
        self._called = int(inp.slot)
        acts, _ = to_actions(items, menu)
        res = check(acts, inp, self.cfg)
        return MacroResult(alloc=res.alloc, actions=res.accepted, rejected=res.rejected, info={"called": True})

    def observe(self, fb: MacroFeedback) -> None:
        if self._called == fb.slot:
            self.history.append(gain_percent(fb))
        self._called = None


MIN_REL_GAIN = 0.01    # an example answer gains at least 1 % of its slot's objective (or finds nothing)


def features(s: Shot) -> set[tuple[str, Any]]:
    """What an example shows: its kind, each value written, each (source link, target link)
    letter pair — the examples together should show every one, so that the model must read
    the data rather than repeat one answer."""
    items = json.loads(s.answer)["a"]
    out: set[tuple[str, Any]] = {("kind", s.kind)}
    for key, v in items:
        out.add(("value", v))
        if ">" in key:
            src, dst = key.split(">")
            out.add(("links", src[-1] + dst[-1]))
    return out


def choose(shots: Sequence[Shot], n: int) -> list[Shot]:
    """Greedy cover of the features (kinds, values, link pairs): each pick adds the most
    features not yet shown (ties → earlier slot), among answers that gain ≥ MIN_REL_GAIN;
    in trace order."""
    pool = [s for s in shots if s.rows <= MAX_ROWS and (s.kind == "none" or s.rel_gain >= MIN_REL_GAIN)]
    chosen: list[Shot] = []
    shown: set[tuple[str, Any]] = set()
    while len(chosen) < n and len(chosen) < len(pool):
        best = max((s for s in pool if s not in chosen), key=lambda s: (len(features(s) - shown), -s.slot))
        chosen.append(best)
        shown |= features(best)
    return sorted(chosen, key=lambda s: s.slot)


def build_examples(cfg: Config, n: int | None = None, seed: int | None = None, load_mb: float | None = None,
                   slots: int = 60, workdir: str | Path | None = None,
                   progress: Callable[[int], None] | None = None) -> tuple[list[Example], dict[str, Any]]:
    """``n`` examples and their provenance, deterministic in the arguments and config."""
    n = int(cfg.llm.n_examples if n is None else n)
    seed = int(cfg.llm.example_seed if seed is None else seed)
    load = float(cfg.llm.example_load_mb if load_mb is None else load_mb)
    prompts = PromptSet.load(cfg)
    teacher = TeacherMacro(cfg, prompts)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        trace = Path(tmp) / "examples.mcap"
        generate_trace(trace, cfg, slots=slots, vehicles=cfg.fleet.n_vehicles, uavs=cfg.fleet.n_uavs,
                       loads=[load], seed=seed, progress=False)
        pipe = Pipeline(cfg, StageChoice("socp", "ddpg", "lp", "none"), seed=seed, built={"macro": teacher},
                        stage_options={"resources": {"learn": False, "seed": seed}})
        for item in iter_slots(str(trace), cfg):
            if not isinstance(item, InputError):
                pipe.run_slot(item)
                if progress is not None:
                    progress(int(item.slot))
    picked = choose(teacher.shots, n)
    meta = {"writer": cfg.llm.example_writer, "seed": seed, "load_mb": load, "slots": slots, "vehicles": cfg.fleet.n_vehicles, "uavs": cfg.fleet.n_uavs,
            "called_slots": len(teacher.shots), "evaluations": teacher.evaluations,
            "picked": [(s.slot, s.kind, round(s.gain, 4)) for s in picked], "seconds": round(time.perf_counter() - t0, 1)}
    return [Example(s.data, s.answer) for s in picked], meta


def header(meta: dict[str, Any]) -> str:
    picked = "; ".join(f"slot {s} ({k}, gain {g:g})" for s, k, g in meta["picked"])
    how = {"pattern": "the pattern answer (all cells of the unused surplus link with the largest give → the failed "
                       "link with the largest need), scored by the LP,",
           }.get(meta.get("writer", ""), "teacher search in the reply language")
    return (f"<!-- generated by `edgesched llm-examples`: {how} on slots of a generated "
            f"training trace (seed {meta['seed']}, {meta['load_mb']:g} Mb, {meta['vehicles']} vehicles, {meta['uavs']} UAVs, "
            f"{meta['slots']} slots; default pipeline); {picked}. Do not edit by hand. -->")


def write_examples(path: str | Path, examples: Sequence[Example], meta: dict[str, Any]) -> None:
    Path(path).write_text(format_examples(examples, header(meta)), encoding="utf-8")
