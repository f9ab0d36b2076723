"""``--macro llm``: the LLM macro-scheduler of paper §III-B-2 / Algorithm 1 step 3.

Per slot: identify failed and surplus tasks; if nothing failed, do not call the model.
Otherwise build P_data, restore the cached static prefix P_sys ⊕ P_eg, evaluate only the
dynamic suffix, decode greedily under the reply grammar within the budget (output tokens;
in serve also wall-clock) — with jump-forward decoding (``llm.jump_forward``) only the
values are decoded, the grammar-forced text in between is injected — keep every complete
action parsed so far, and run them through the deterministic checker.  No model → the heuristic, with a logged warning.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import Future
from functools import lru_cache
from pathlib import Path
from typing import Any

import structlog

from edgesched.core.config import Config
from edgesched.core.contracts import MacroInput, MacroResult, StageError
from edgesched.macro.actions import grammar_from_schema, parse_partial, reply_schema
from edgesched.macro.checker import check
from edgesched.macro.facts import slot_facts
from edgesched.macro.heuristic import HeuristicMacro
from edgesched.macro.llm.cache import default_cache_dir
from edgesched.macro.llm.engine import EngineError, EngineParams, LlamaEngine, PrefixInfo, _Llama
from edgesched.macro.llm.jump import Automaton, Unsupported
from edgesched.macro.llm.prompt import ChatRenderer, PromptError, PromptSet, StaticPrefix

log = structlog.get_logger("edgesched.llm")


@lru_cache(maxsize=256)
def _grammar(schema_json: str) -> str:
    return grammar_from_schema(json.loads(schema_json))


@lru_cache(maxsize=256)
def _automaton(schema_json: str) -> Automaton | None:
    """The jump-forward matcher of a reply schema (None: a schema it does not model)."""
    try:
        return Automaton(json.loads(schema_json))
    except Unsupported as exc:
        log.warning("macro.llm.jump_forward_unsupported", error=str(exc))
        return None


def build_static(prompts: PromptSet, model_facts: dict[str, Any]) -> StaticPrefix:
    return StaticPrefix.build(prompts, ChatRenderer(model_facts.get("chat_template"), model_facts.get("bos", ""),
                                                    model_facts.get("eos", "")))


def interpret_reply(text: str, stop: str) -> tuple[list[Any], str, str | None]:
    """(actions to check, rationale, error) of a model reply.  A reply cut by a budget
    keeps its complete actions; a reply that is not valid JSON (a syntax error, or the
    model stopped before the document was complete) yields no action and an error."""
    reply = parse_partial(text)
    if reply.error is not None:
        return [], "", reply.error
    if stop == "eog" and not reply.complete:
        return [], "", "reply ended before the JSON document was complete"
    return list(reply.actions), reply.rationale or "", None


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
        self._totals: dict[str, Any] = {"slots": 0, "calls": 0, "fallbacks": 0, "fallback_reasons": {}, "invalid_replies": 0, "accepted": 0,
                                        "rejected": 0, "by_reason": {}, "stops": {}, "generated_tokens": 0,
                                        "sampled_tokens": 0}
        try:
            params = EngineParams.from_config(cfg, model_path)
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
                         state_bytes=self.prefix.state_bytes, cache=self.prefix.path)
            except Exception as exc:  # noqa: BLE001 - any failure to get ready means: fall back
                self._fall_back(f"{type(exc).__name__}: {exc}")
        return self.engine is not None and self.static is not None

    def warmup(self) -> None:
        """Load the model and restore or compute the prefix cache (the daemon calls it);
        in serve mode also calibrate the per-token times the wall-clock budget relies on."""
        if self.ensure_ready() and self.mode == "serve":
            try:
                probe = self.engine.tokenize("failed=[] surplus=[] " * 4)
                est = self.engine.calibrate(probe, n_decode=8).result()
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
        t = self._totals
        return {"macro_llm": {**t, "by_reason": dict(sorted(t["by_reason"].items())),
                              "stops": dict(sorted(t["stops"].items()))}}

    def _count(self, res: MacroResult) -> MacroResult:
        t = self._totals
        t["slots"] += 1
        info = res.info
        if info.get("fallback"):
            t["fallbacks"] += 1
            reason = str(info.get("fallback_reason", "")).split(":")[0] or "unknown"
            t["fallback_reasons"][reason] = t["fallback_reasons"].get(reason, 0) + 1
        if info.get("called") and "stop" in info:
            t["calls"] += 1
            t["invalid_replies"] += int(info.get("invalid_reply", 0))
            t["stops"][info["stop"]] = t["stops"].get(info["stop"], 0) + 1
            t["generated_tokens"] += int(info.get("generated_tokens", 0))
            t["sampled_tokens"] += int(info.get("sampled_tokens", 0))
        t["accepted"] += len(res.actions)
        t["rejected"] += len(res.rejected)
        for k, v in info.get("by_reason", {}).items():
            t["by_reason"][k] = t["by_reason"].get(k, 0) + v
        return res

    def close(self) -> None:
        if self.engine is not None:
            self.engine.close()
            self.engine = None

    # -------------------------------------------------------------- the stage
    def _fallback_result(self, inp: MacroInput, reason: str) -> MacroResult:
        res = self.heuristic.adjust(inp)
        return MacroResult(res.alloc, res.actions, res.rejected, res.rationale,
                           {**res.info, "fallback": "heuristic", "fallback_reason": reason}, res.timings_ms)

    def adjust(self, inp: MacroInput) -> MacroResult:
        return self._count(self._adjust(inp))

    def _adjust(self, inp: MacroInput) -> MacroResult:
        t0 = time.perf_counter()
        deadline = time.monotonic() + self.cfg.llm.wall_budget_ms / 1e3 if self.mode == "serve" else None
        facts = slot_facts(inp, self.cfg)
        base = {"failed": facts.n_failed, "surplus": facts.n_surplus}
        if not facts.failed:
            return MacroResult(alloc=inp.alloc, info={"called": False, **base},
                               timings_ms={"total": (time.perf_counter() - t0) * 1e3})
        if not self.ensure_ready():
            return self._fallback_result(inp, self.fallback_reason or "model unavailable")
        assert self.engine is not None and self.static is not None
        data = self.prompts.data_text(facts)
        schema = (reply_schema(self.cfg, [s.vehicle for s in facts.surplus], [f.vehicle for f in facts.failed])
                  if self.cfg.llm.narrow_grammar else reply_schema(self.cfg))
        try:
            full = self.static.full_text(data)
            sj = json.dumps(schema)
            gen = self.engine.generate(full, int(self.cfg.llm.token_budget), _grammar(sj), deadline,
                                       jump=_automaton(sj) if self.cfg.llm.jump_forward else None).result()
        except Exception as exc:  # noqa: BLE001 - never an exception out of adjust
            log.warning("macro.llm.call_failed", slot=inp.slot, error=f"{type(exc).__name__}: {exc}")
            return self._fallback_result(inp, f"{type(exc).__name__}: {exc}")
        actions, rationale, error = interpret_reply(gen.text, gen.stop)
        if error is not None:
            log.warning("macro.llm.invalid_reply", slot=inp.slot, error=error, reply=gen.text[:200])
        res = check(actions, inp, self.cfg)
        info = {"called": True, **base, "prompt_tokens": gen.n_suffix, "prompt_evaluated": gen.n_prompt_evaluated,
                "generated_tokens": gen.n_generated, "sampled_tokens": gen.n_sampled, "forced_tokens": gen.n_forced,
                "head_tokens": gen.n_head, "decode_steps": gen.n_steps, "jump_forward": gen.jump,
                "stop": gen.stop, "invalid_reply": int(error is not None), "actions_parsed": len(actions),
                "accepted": len(res.accepted), "rejected": len(res.rejected), "by_reason": res.by_reason}
        if gen.desync:
            info["jump_desync"] = gen.desync
        timings = {k: float(v) for k, v in gen.timings_ms.items()}
        if self.mode == "serve" and gen.stop == "wall_budget" and not actions and self.cfg.llm.serve_fallback:
            fb = self._fallback_result(inp, "wall_budget: no complete action")
            log.info("macro.llm.wall_budget_fallback", slot=inp.slot, prompt_tokens=gen.n_suffix,
                     heuristic_actions=len(fb.actions))
            timings.update(fb.timings_ms)
            timings["macro_total"] = (time.perf_counter() - t0) * 1e3
            info.update({k: v for k, v in fb.info.items() if k not in ("called",)},
                        accepted=len(fb.actions), rejected=len(fb.rejected), by_reason=dict(fb.info.get("by_reason", {})))
            return MacroResult(alloc=fb.alloc, actions=fb.actions, rejected=fb.rejected, rationale=fb.rationale,
                               info=info, timings_ms=timings)
        timings["macro_total"] = (time.perf_counter() - t0) * 1e3
        log.info("macro.llm", slot=inp.slot, rationale=rationale, accepted=len(res.accepted),
                 rejected=len(res.rejected), by_reason=res.by_reason, stop=gen.stop,
                 prompt_tokens=gen.n_suffix, generated_tokens=gen.n_generated, sampled_tokens=gen.n_sampled)
        return MacroResult(alloc=res.alloc, actions=res.accepted, rejected=res.rejected, rationale=rationale,
                           info=info, timings_ms=timings)
