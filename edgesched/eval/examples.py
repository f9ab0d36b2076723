"""Few-shot examples P_eg from real generated slots (``edgesched llm-examples``).

The paper writes its examples offline with a large model.  Here a *teacher* writes them: an
exhaustive search within the LLM's own reply language (``macro/llm/reply.py``): for a slot,
every ordered choice of ``n_actions`` distinct menu entries is applied through the checker
and scored as the pipeline will score it — the best executed objective (LP on the adjusted
allocation, FIFO queues simulated) of the plan and of its proper subsets
(``pipeline.action_subsets``); the best choice is the answer, and each clause of its
rationale states the first true reason of its entry (``reply.stated_reason``).
``llm.example_writer = pattern`` answers with the first ``n_actions`` entries instead.

The slots come from a trace generated with a training seed (``llm.example_seed``, load
``llm.example_load_mb``; never an evaluation seed and never the bundled traces) played
through the default pipeline (SOCP, DDPG, LP) with the teacher as its macro stage, so the
examples show the regime the LLM meets.  Examples are chosen to cover the answers (which
entries, which reasons) by a greedy cover, and written with their provenance.
"""

from __future__ import annotations

import itertools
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
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm.prompt import Example, PromptSet, format_examples
from edgesched.macro.llm.reply import Menu, build_menu, dump, stated_reason, to_actions
from edgesched.macro.llm.stage import gain_percent
from edgesched.offload.lp import LpOffload, score_allocation
from edgesched.pipeline import Pipeline

MAX_ROWS = 9        # an example shows at most this many data rows (the menu and the history)


def teach(inp: MacroInput, menu: Menu, cfg: Config, lp: LpOffload) -> tuple[tuple[int, ...], float, float, int]:
    """(chosen entries, objective before, after, LP evaluations) of the exhaustive search: a
    choice scores the best objective of its non-empty subsets (as LP(2)'s candidates do)."""
    base, _ = score_allocation(inp, inp.alloc, cfg, lp)
    cache: dict[tuple[int, ...], float] = {}

    def score(sub: tuple[int, ...]) -> float:
        if sub not in cache:
            acts, _ = to_actions(sub, menu)
            res = check(acts, inp, cfg)
            cache[sub] = score_allocation(inp, res.alloc, cfg, lp)[0] if res.accepted else base
        return cache[sub]

    n = menu.n_actions
    best: tuple[float, float, tuple[int, ...]] | None = None
    for choice in itertools.permutations(range(1, len(menu.entries) + 1), n):
        subs = [c for k in range(1, n + 1) for c in itertools.combinations(choice, k)]
        key = (min(score(c) for c in subs), score(choice), choice)
        if best is None or key < best:
            best = key
    assert best is not None
    return best[2], base, min(base, best[0]), len(cache) + 1


def pattern_answer(menu: Menu) -> tuple[int, ...]:
    """``llm.example_writer = pattern``: the first ``n_actions`` entries (the menu's own ranking)."""
    return tuple(range(1, menu.n_actions + 1))


def kind(menu: Menu, chosen: Sequence[int]) -> str:
    t = sum(1 for n in chosen if menu.entry(n).transfer)
    p = len(chosen) - t
    if t and p:
        return "transfer+power"
    if t >= 2:
        return "two transfers"
    if p >= 2:
        return "two powers"
    return "one action" if chosen else "none"


@dataclass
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
        if not menu.entries:
            return MacroResult(alloc=inp.alloc, info={"called": False})
        if self.cfg.llm.example_writer == "pattern":
            chosen = pattern_answer(menu)
            before, _ = score_allocation(inp, inp.alloc, self.cfg, self.lp)
            acts, _ = to_actions(chosen, menu)
            after, _ = score_allocation(inp, check(acts, inp, self.cfg).alloc, self.cfg, self.lp)
            evals = 2
        else:
            chosen, before, after, evals = teach(inp, menu, self.cfg, self.lp)
        self.evaluations += evals
        data = self.prompts.data_text(menu, list(self.history))
        answer = dump(chosen, [stated_reason(menu.entry(n)) for n in chosen], menu)
        self.shots.append(Shot(int(inp.slot), data, answer, kind(menu, chosen), before - after, data.count("\n") + 1, before))
        self._called = int(inp.slot)
        acts, _ = to_actions(chosen, menu)
        res = check(acts, inp, self.cfg)
        return MacroResult(alloc=res.alloc, actions=res.accepted, rejected=res.rejected, info={"called": True})

    def observe(self, fb: MacroFeedback) -> None:
        if self._called == fb.slot:
            self.history.append(gain_percent(fb))
        self._called = None


MIN_REL_GAIN = 0.01    # an example answer gains at least 1 % of its slot's objective (or finds nothing)


def features(s: Shot) -> set[tuple[str, Any]]:
    """What an example shows: its kind, each entry number chosen (first and second), each
    reason stated — the examples together should show every one, so that no single answer is
    taught (the bundled 135 M model still mostly repeats the examples' commonest one: docs/llm.md)."""
    ans = json.loads(s.answer)
    out: set[tuple[str, Any]] = {("kind", s.kind)}
    for k, n in enumerate(ans["a"]):
        out.add((f"pick{k}", n))
    for part in ans["r"].split("; "):
        out.add(("reason", part.split(": ")[-1]))
    return out


def choose(shots: Sequence[Shot], n: int) -> list[Shot]:
    """Greedy cover of the features (kinds, entries chosen, reasons): each pick adds the most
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
    how = {"pattern": "the first rows of the menu, scored by the LP,",
           }.get(meta.get("writer", ""), "the best choice of menu entries by the executed objective (LP, with its subsets)")
    return (f"<!-- generated by `edgesched llm-examples`: {how} on slots of a generated "
            f"training trace (seed {meta['seed']}, {meta['load_mb']:g} Mb, {meta['vehicles']} vehicles, {meta['uavs']} UAVs, "
            f"{meta['slots']} slots; default pipeline); {picked}. Do not edit by hand. -->")


def write_examples(path: str | Path, examples: Sequence[Example], meta: dict[str, Any]) -> None:
    Path(path).write_text(format_examples(examples, header(meta)), encoding="utf-8")
