"""``--macro llm``: the LLM macro-scheduler of paper §III-B-2 / Algorithm 1 step 3.

Per slot: identify failed and surplus tasks (``facts.py``); if nothing failed, or no valid
action exists, the model is not called.  Otherwise the slot's numbered candidate actions
(``reply.build_menu``) and the historical feedback of the last slots form P_data, appended
to the cached static prefix P_sys ⊕ P_eg; llama.cpp evaluates only that suffix and the
model chooses ``min(llm.max_actions, K)`` entries, one token each, under the decision's
grammar (𝒜_LLM).  Every chosen entry goes through the deterministic checker.

The rationale ℛ_CoT is written AFTER the decision, off the slot's critical path
(:meth:`LlmMacro.write_rationale`): replay calls it right after the slot, ``serve`` after
the slot's assignment is published (key ``assign/rationale``); it resumes the decision's KV
cache, so only its own tokens are evaluated, and a decision of the next slot preempts it.
The assignment itself carries no LLM rationale (``macro.rationale`` is empty), so serve
and replay publish the same assignments.

Serve: the decision's deadline is the earlier of ``llm.wall_budget_ms`` and the slot's own
(``MacroInput.deadline``).  It is a hard bound: the stage stops waiting at the deadline,
aborts the llama.cpp call (``engine.LlamaEngine.abort``) and applies the heuristic's actions
(``fallback_reason = wall_budget``); the call's CPU is freed within one graph node.

Labels: ``info["decided_by"]`` is ``llm`` (the model's entries), ``heuristic`` (a fallback
— model unavailable, a failed call, or in serve no entry chosen by the deadline;
``info["fallback_reason"]``) or ``none`` (not called).  The summary counts each, fallbacks
by reason, and the rationales written and complete.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import structlog

from edgesched.core.config import Config
from edgesched.core.contracts import MacroFeedback, MacroInput, MacroResult, StageError
from edgesched.macro.checker import check
from edgesched.macro.facts import SlotFacts, slot_facts
from edgesched.macro.heuristic import HeuristicMacro
from edgesched.macro.llm.cache import default_cache_dir
from edgesched.macro.llm.engine import EngineError, EngineParams, Generation, LlamaEngine, PrefixInfo, _Llama
from edgesched.macro.llm.prompt import ChatRenderer, PromptError, PromptSet, StaticPrefix
from edgesched.macro.llm.reply import Constraint, Menu, build_menu, parse, rationale_constraint

log = structlog.get_logger("edgesched.llm")

DECIDED_BY = ("llm", "heuristic", "none")


@dataclass(frozen=True)
class _Decided:
    """What the rationale of a decided slot needs: its menu, the chosen entries, the call."""
    slot: int
    menu: Menu
    chosen: tuple[int, ...]
    reply: str
    call_id: int


def build_static(prompts: PromptSet, model_facts: dict[str, Any]) -> StaticPrefix:
    return StaticPrefix.build(prompts, ChatRenderer(model_facts.get("chat_template"), model_facts.get("bos", ""),
                                                    model_facts.get("eos", "")))


def gain_percent(fb: MacroFeedback) -> int:
    """The historical-feedback number of one slot: the adjustment's objective gain in % of
    the slot's objective (0 when it was not kept)."""
    if not fb.kept or fb.base <= 0:
        return 0
    return int(round(100.0 * fb.gain / fb.base))


class LlmMacro:
    name = "llm"

    def __init__(self, cfg: Config, mode: str = "replay", cache_dir: str | Path | None = None,
                 model_path: str | None = None, **_: object) -> None:
        self.cfg = cfg
        self.mode = mode
        try:
            self.prompts = PromptSet.load(cfg)
        except PromptError as exc:
            raise StageError(f"macro stage 'llm': {exc}") from exc
        self.heuristic = HeuristicMacro(cfg)
        self.cache_dir = default_cache_dir(str(cache_dir) if cache_dir else cfg.llm.cache_dir)
        self.static: StaticPrefix | None = None
        self.prefix: PrefixInfo | None = None
        self.fallback_reason: str | None = None
        self.engine: LlamaEngine | None = None
        self._ready: Future | None = None
        self.model_path: str = ""
        self.history: deque[int] = deque(maxlen=max(0, int(cfg.llm.history_slots)))
        self._called_slot: int | None = None
        self._decided: _Decided | None = None
        self._lock = threading.Lock()
        self._calibrated = False                       # the wall-budget estimates were measured (or restored)
        self._restored_estimates: dict[str, float] | None = None
        self._totals: dict[str, Any] = {
            "slots": 0, "calls": 0, "decided_by": {k: 0 for k in DECIDED_BY}, "fallback_reasons": {},
            "not_called": {}, "invalid_replies": 0, "accepted": 0, "rejected": 0, "by_reason": {}, "stops": {},
            "generated_tokens": 0, "sampled_tokens": 0, "rationales": 0, "kept": 0, "complete": 0, "decided": 0,
            "abandoned": 0, "rationale_stops": {}, "threads": {}}
        try:
            params = EngineParams.from_config(cfg, model_path, self.cache_dir)
            self.model_path = params.model_path
            self.engine = LlamaEngine(params, self.cache_dir)
            self._ready = self.engine.submit(self._prepare)
        except EngineError as exc:
            self._fall_back(str(exc))
        if mode == "serve":
            self.ensure_ready()          # Algorithm 1: pre-compute C_KV before the first slot

    # -------------------------------------------------------------- setup (worker thread)
    def _prepare(self, m: _Llama) -> tuple[StaticPrefix, PrefixInfo]:
        static = build_static(self.prompts, {"chat_template": m.chat_template, "bos": m.bos, "eos": m.eos})
        info = m.prepare_prefix(static.text, None, self.cache_dir)
        self.model_path = m.p.model_path
        self.requantize_s = m.requantize_s
        return static, info

    def _fall_back(self, reason: str) -> None:
        self.fallback_reason = reason
        log.warning("macro.llm.fallback", reason=reason, fallback="heuristic")
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    def ensure_ready(self) -> bool:
        """Wait for the model and the prefix cache; False (and fallback) if they failed."""
        if self._ready is not None:
            fut, self._ready = self._ready, None
            try:
                self.static, self.prefix = fut.result()
                log.info("macro.llm.ready", prefix_tokens=self.prefix.n_tokens, from_disk=self.prefix.from_disk,
                         eval_ms=round(self.prefix.eval_ms, 1), load_ms=round(self.prefix.load_ms, 1),
                         state_bytes=self.prefix.state_bytes, cache=self.prefix.path, model=self.model_path)
            except Exception as exc:  # noqa: BLE001 - any failure to get ready means: fall back
                self._fall_back(f"{type(exc).__name__}: {exc}")
        return self.engine is not None and self.static is not None

    def warmup(self) -> None:
        """Load the model and restore or compute the prefix cache (the daemon calls it);
        in serve mode also calibrate the per-token times the wall-clock budget relies on
        (or take those of a restored checkpoint, :meth:`load_carried_state`)."""
        if self.ensure_ready() and self.mode == "serve":
            if self._restored_estimates:
                est = dict(self._restored_estimates)
                self.engine.submit(lambda m: [setattr(m, k, v) for k, v in est.items()]).result()
                self._calibrated = True
                log.info("macro.llm.calibration_restored", **{k: round(v * 1e3, 3) for k, v in est.items()})
                return
            try:
                probe = self.engine.tokenize("1 f1g2 s2g9\n2 f2v3 s1v5\n3 f1g p17\nh +1\n")
                est = self.engine.calibrate(probe, n_decode=4).result()
                self._calibrated = True
                log.info("macro.llm.calibrated", **{k: round(v * 1e3, 3) for k, v in est.items()})
            except Exception as exc:  # noqa: BLE001 - calibration is an optimisation, never fatal
                log.warning("macro.llm.calibration_failed", error=str(exc))

    def model_info(self) -> dict[str, Any]:
        p = self.prefix
        return {"model_path": self.model_path, "model_key": p.model_key if p else None,
                "prefix_tokens": p.n_tokens if p else None, "prefix_from_disk": p.from_disk if p else None,
                "prefix_cache": p.path if p else None, "fallback": self.fallback_reason}

    def summary(self) -> dict[str, Any]:
        """Counts over the slots adjusted so far (merged into the run summary)."""
        with self._lock:
            t = json_copy(self._totals)
        decided = t["decided_by"].get("llm", 0)
        t["rationale_complete_share"] = (t["complete"] / decided) if decided else None
        for k in ("by_reason", "stops", "fallback_reasons", "not_called", "rationale_stops", "threads"):
            t[k] = dict(sorted(t[k].items()))
        if self.engine is not None:
            t["engine"] = {"aborted": self.engine.aborted, "preempted": self.engine.preempted}
        return {"macro_llm": t}

    def observe(self, fb: MacroFeedback) -> None:
        """Historical feedback: the effect of the adjustment of a slot the model decided."""
        if self._called_slot is not None and fb.slot == self._called_slot:
            self.history.append(gain_percent(fb))
            self._totals["kept"] += int(fb.kept)
        self._called_slot = None

    # -------------------------------------------------------------- carried state (the daemon's checkpoint)
    ESTIMATES = ("sec_per_prompt_token", "sec_per_decode_token", "sec_per_batch_token", "sec_per_sample")

    def carried_state(self) -> dict[str, Any]:
        """The historical feedback of the last called slots, the slot awaiting its feedback,
        and the wall-budget per-token estimates (a restart takes them instead of measuring)."""
        est = None
        m = getattr(self.engine, "_llama", None) if self.engine is not None else None
        if m is not None and self._calibrated:
            est = {k: float(getattr(m, k)) for k in self.ESTIMATES}
        return {"history": [int(h) for h in self.history], "called_slot": self._called_slot, "estimates": est}

    def load_carried_state(self, d: dict[str, Any]) -> None:
        """Restore :meth:`carried_state` (ValueError, nothing changed, when it is not one)."""
        hist, called, est = d["history"], d["called_slot"], d.get("estimates")
        if not isinstance(hist, list) or any(type(h) is not int for h in hist):
            raise ValueError("llm history must be a list of integers")
        if called is not None and type(called) is not int:
            raise ValueError("llm called_slot must be an integer or null")
        if est is not None:
            if not isinstance(est, dict) or set(est) != set(self.ESTIMATES) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < 60 for v in est.values()):
                raise ValueError("llm estimates must be the per-token times in seconds")
        self.history.clear()
        self.history.extend(hist)
        self._called_slot = called
        self._restored_estimates = None if est is None else {k: float(v) for k, v in est.items()}

    def _count(self, res: MacroResult) -> MacroResult:
        with self._lock:
            t = self._totals
            t["slots"] += 1
            info = res.info
            by = info.get("decided_by", "none")
            t["decided_by"][by] = t["decided_by"].get(by, 0) + 1
            if by == "heuristic":
                reason = str(info.get("fallback_reason", "")).split(":")[0] or "unknown"
                t["fallback_reasons"][reason] = t["fallback_reasons"].get(reason, 0) + 1
                t["abandoned"] += int(bool(info.get("abandoned")))
            if by == "none":
                why = str(info.get("not_called", "no_failed_task"))
                t["not_called"][why] = t["not_called"].get(why, 0) + 1
            if "stop" in info:
                t["calls"] += 1
                t["invalid_replies"] += int(info.get("invalid_reply", 0))
                t["stops"][info["stop"]] = t["stops"].get(info["stop"], 0) + 1
                t["generated_tokens"] += int(info.get("generated_tokens", 0))
                t["sampled_tokens"] += int(info.get("sampled_tokens", 0))
                t["decided"] += int(bool(info.get("decided")) and by == "llm")     # every entry chosen
            t["accepted"] += len(res.actions)
            t["rejected"] += len(res.rejected)
            for k, v in info.get("by_reason", {}).items():
                t["by_reason"][k] = t["by_reason"].get(k, 0) + v
        if by == "llm":
            self._called_slot = int(info.get("slot", -1))
        return res

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    # -------------------------------------------------------------- the stage
    def _fallback_result(self, inp: MacroInput, reason: str, extra: dict[str, Any] | None = None,
                         timings: dict[str, float] | None = None) -> MacroResult:
        res = self.heuristic.adjust(inp)
        info = {**(extra or {}), **res.info, "slot": int(inp.slot), "decided_by": "heuristic", "fallback_reason": reason}
        return MacroResult(res.alloc, res.actions, res.rejected, res.rationale, info, {**(timings or {}), **res.timings_ms})

    def adjust(self, inp: MacroInput) -> MacroResult:
        return self._count(self._adjust(inp))

    def prompt_parts(self, facts: SlotFacts) -> tuple[str, Menu]:
        """(P_data, menu) of a slot."""
        menu = build_menu(facts, self.cfg)
        return self.prompts.data_text(menu, list(self.history)), menu

    def _adjust(self, inp: MacroInput) -> MacroResult:
        t0 = time.perf_counter()
        self._decided = None
        deadline = time.monotonic() + self.cfg.llm.wall_budget_ms / 1e3 if self.mode == "serve" else None
        if deadline is not None and inp.deadline is not None:      # what is left of the slot's own budget
            deadline = min(deadline, inp.deadline)
        facts = slot_facts(inp, self.cfg)
        base: dict[str, Any] = {"slot": int(inp.slot), "failed": facts.n_failed, "surplus": facts.n_surplus}
        if not facts.failed:
            return MacroResult(alloc=inp.alloc, info={"called": False, "decided_by": "none", "not_called": "no_failed_task", **base},
                               timings_ms={"total": (time.perf_counter() - t0) * 1e3})
        data, menu = self.prompt_parts(facts)
        if not menu.entries:
            return MacroResult(alloc=inp.alloc, info={"called": False, "decided_by": "none", "not_called": "no_valid_action", **base},
                               timings_ms={"total": (time.perf_counter() - t0) * 1e3})
        facts_ms = (time.perf_counter() - t0) * 1e3
        if not self.ensure_ready():
            return self._fallback_result(inp, f"model_unavailable: {self.fallback_reason or ''}", {"called": True, **base})
        assert self.engine is not None and self.static is not None
        fut: Future | None = None
        try:
            full = self.static.full_text(data)
            fut = self.engine.generate(full, int(self.cfg.llm.token_budget), Constraint(menu), deadline,
                                       jump=bool(self.cfg.llm.jump_forward))
            # serve: a hard bound — stop waiting at the deadline, abort the call
            gen: Generation = fut.result(None if deadline is None else max(0.0, deadline - time.monotonic()))
        except FutureTimeout:
            self.engine.abort(fut)
            log.info("macro.llm.abandoned", slot=inp.slot)
            fb = self._fallback_result(inp, "wall_budget: abandoned at the deadline",
                                       {"called": True, **base, "abandoned": True, "menu_actions": len(menu.entries)})
            fb.timings_ms["macro_total"] = (time.perf_counter() - t0) * 1e3
            return fb
        except Exception as exc:  # noqa: BLE001 - never an exception out of adjust
            log.warning("macro.llm.call_failed", slot=inp.slot, error=f"{type(exc).__name__}: {exc}")
            return self._fallback_result(inp, f"call_failed: {type(exc).__name__}: {exc}", {"called": True, **base})
        reply = parse(gen.text, menu)
        if reply.error is not None:
            log.warning("macro.llm.invalid_reply", slot=inp.slot, error=reply.error, reply=gen.text[:200])
        res = check(reply.actions, inp, self.cfg)
        info = {"called": True, **base, "prompt_tokens": gen.n_suffix, "prompt_evaluated": gen.n_prompt_evaluated,
                "generated_tokens": gen.n_generated, "sampled_tokens": gen.n_sampled, "forced_tokens": gen.n_forced,
                "head_tokens": gen.n_head, "decode_steps": gen.n_steps, "jump_forward": gen.jump, "stop": gen.stop,
                "decided": reply.decided, "invalid_reply": int(reply.error is not None),
                "actions_parsed": len(reply.actions), "accepted": len(res.accepted), "rejected": len(res.rejected),
                "by_reason": res.by_reason, "menu_actions": len(menu.entries), "chosen": list(reply.chosen),
                "reply": gen.text}
        if gen.desync:
            info["jump_desync"] = gen.desync
        timings = {k: float(v) for k, v in gen.timings_ms.items()}
        timings["facts"] = facts_ms
        timings["cpu"] = gen.cpu_ms                   # the worker thread's CPU time (work, whatever the load)
        timings["threads"] = float(gen.threads[0])    # a prompt batch's threads (adaptive: the CPUs left free)
        with self._lock:
            key = f"{gen.threads[0]}/{gen.threads[1]}"
            self._totals["threads"][key] = self._totals["threads"].get(key, 0) + 1
        if self.mode == "serve" and not reply.actions and self.cfg.llm.serve_fallback \
                and gen.stop in ("wall_budget", "aborted"):
            log.info("macro.llm.wall_budget_fallback", slot=inp.slot, prompt_tokens=gen.n_suffix)
            fb = self._fallback_result(inp, "wall_budget: no entry chosen in time", info, timings)
            fb.timings_ms["macro_total"] = (time.perf_counter() - t0) * 1e3
            return fb
        info["decided_by"] = "llm"
        if reply.decided and gen.stop == "eog":
            self._decided = _Decided(int(inp.slot), menu, tuple(reply.chosen), gen.text, gen.call_id)
        timings["macro_total"] = (time.perf_counter() - t0) * 1e3
        log.info("macro.llm", slot=inp.slot, chosen=list(reply.chosen), accepted=len(res.accepted),
                 rejected=len(res.rejected), by_reason=res.by_reason, stop=gen.stop,
                 prompt_tokens=gen.n_suffix, sampled_tokens=gen.n_sampled, threads=list(gen.threads))
        return MacroResult(alloc=res.alloc, actions=res.accepted, rejected=res.rejected, rationale="",
                           info=info, timings_ms=timings)

    # -------------------------------------------------------------- the rationale (after the decision)
    def write_rationale(self, slot: int) -> Future | None:
        """Start writing the rationale of ``slot``'s decision (the last one the model made);
        a Future of its body (``records.rationale`` fields: ``text``, ``complete``, ``stop``,
        the chosen entries and their labels).  None when the slot was not decided by the
        model.  The Future always completes: a rationale preempted by the next decision,
        cancelled or failed is returned incomplete, with its stop."""
        d, self._decided = self._decided, None
        if d is None or d.slot != int(slot) or self.engine is None:
            return None
        out: Future = Future()
        fut = self.engine.resume(int(self.cfg.llm.rationale_tokens), rationale_constraint(d.menu, d.chosen),
                                 check=lambda m: m.n_calls == d.call_id)

        def done(f: Future) -> None:
            gen, stop = None, "cancelled"
            if not f.cancelled():
                try:
                    gen = f.result()
                    stop = gen.stop
                except Exception as exc:  # noqa: BLE001 - reported in the body, never raised
                    stop = f"failed: {type(exc).__name__}: {exc}"
            text = d.reply + (gen.text if gen is not None else "")
            reply = parse(text, d.menu)
            body = rationale_body(d, reply, stop, gen)
            with self._lock:
                t = self._totals
                t["rationales"] += 1
                t["complete"] += int(reply.complete)
                k = stop.split(":")[0]
                t["rationale_stops"][k] = t["rationale_stops"].get(k, 0) + 1
            out.set_result(body)

        fut.add_done_callback(done)
        return out


def rationale_body(d: _Decided, reply: Any, stop: str, gen: Generation | None) -> dict[str, Any]:
    """The deterministic part of a rationale message (no timings)."""
    entries = []
    for n in d.chosen:
        e = d.menu.entry(n)
        entries.append({"n": int(n), "row": e.row(n), "key": e.key, "value": int(e.value), "need": int(e.need),
                        "give": int(e.give), "reasons": list(e.reasons)})
    labels = {k: v[0] for k, v in sorted(d.menu.rows.items())}
    return {"text": reply.rationale, "complete": bool(reply.complete), "stop": stop, "chosen": list(d.chosen),
            "entries": entries, "labels": labels, "reply": d.reply + ((gen.text if gen is not None else "")),
            "sampled_tokens": int(gen.n_sampled) if gen is not None else 0,
            "forced_tokens": int(gen.n_forced) if gen is not None else 0,
            "decode_steps": int(gen.n_steps) if gen is not None else 0}


def json_copy(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: json_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [json_copy(v) for v in x]
    return x
