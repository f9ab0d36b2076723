"""Latency of one LLM macro decision on a trace's failing slots, per decoding variant.

    python benchmarks/llm_decision.py [--trace traces/dense.mcap] [--slots 10]
        [--variants "jump_forward=true;jump_forward=false;jump_forward=true,max_listed=3"]
        [--trajectory socp --resources static] [--json benchmarks/results/llm_decision.json]

The trace is replayed once with no macro-adjustment, recording the macro stage's inputs of
the slots with failed tasks; then every variant (``[llm]`` overrides) decides each of those
same inputs, round-robin (slot by slot, variant by variant) so that a change of machine load
hits all variants alike.  Replay mode: token budget only, no wall-clock budget.  Reports
medians of the stage's timings (``macro_total``, ``prompt_eval``, ``decode``), token counts
and checker results; the load average is recorded with the results.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from edgesched import pipeline as stages
from edgesched.apps.replay import run_replay
from edgesched.core.config import Config, load
from edgesched.core.contracts import StageChoice
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm.make_examples import HEADER, build_examples
from edgesched.macro.llm.prompt import DATA_FILE, EXAMPLES_FILE, SYSTEM_FILE, PromptSet, format_examples, prompt_dir
from edgesched.macro.llm.stage import LlmMacro
from edgesched.pipeline import Pipeline


class Recorder:
    """The ``none`` macro stage, keeping the inputs of slots with failed tasks."""
    name = "none"

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.inner = stages.build_stage("macro", "none", cfg)
        self.inputs: list[Any] = []

    def adjust(self, inp):
        if slot_facts(inp, self.cfg).failed:
            self.inputs.append(inp)
        return self.inner.adjust(inp)


def parse_variant(text: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        k, v = part.split("=", 1)
        out[k.strip()] = json.loads(v.strip())
    return out


def variant_cfg(cfg: Config, over: dict[str, Any], tmp: Path) -> Config:
    """``cfg`` with the ``[llm]`` overrides; its prompts (few-shot examples regenerated for
    it) in a directory of its own."""
    v = dataclasses.replace(cfg, llm=dataclasses.replace(cfg.llm, **over))
    d = tmp / ("prompts-" + "-".join(f"{k}{json.dumps(x)}" for k, x in sorted(over.items())).replace('"', ""))
    d.mkdir(parents=True, exist_ok=True)
    src = prompt_dir(cfg)
    for name in (SYSTEM_FILE, DATA_FILE):
        (d / name).write_text((src / name).read_text(encoding="utf-8"), encoding="utf-8")
    v = dataclasses.replace(v, llm=dataclasses.replace(v.llm, prompt_dir=str(d)))
    ps = PromptSet.load(v)            # no examples file yet: system and data templates only
    (d / EXAMPLES_FILE).write_text(format_examples(build_examples(v, v.llm.n_examples, v.llm.example_seed, prompts=ps),
                                                   HEADER), encoding="utf-8")
    return v


def _med(xs: list[float]) -> float:
    return float(statistics.median(xs)) if xs else 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=10)
    ap.add_argument("--variants", default="jump_forward=true;jump_forward=false")
    ap.add_argument("--trajectory", default="socp")
    ap.add_argument("--resources", default="static")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="benchmarks/results/llm_decision.json")
    args = ap.parse_args()
    cfg = load(None)
    load0 = os.getloadavg()
    rec = Recorder(cfg)
    choice = StageChoice(trajectory=args.trajectory, resources=args.resources, macro="none")
    pipe = Pipeline(cfg, choice, seed=args.seed, built={"macro": rec})
    run_replay(args.trace, cfg, choice, seed=args.seed, slots=args.slots, pipeline=pipe)
    print(f"{len(rec.inputs)} of {args.slots} slots have failed tasks", file=sys.stderr)
    variants = [parse_variant(v) for v in args.variants.split(";")]
    with tempfile.TemporaryDirectory() as tmp:
        macros = []
        for over in variants:
            m = LlmMacro(variant_cfg(cfg, over, Path(tmp)), mode="replay")
            if not m.ensure_ready():
                raise SystemExit(f"model not ready: {m.fallback_reason}")
            m.adjust(rec.inputs[0])                      # warm-up call, not counted
            macros.append(m)
        results: list[list[dict[str, Any]]] = [[] for _ in variants]
        for k, inp in enumerate(rec.inputs):
            for i, m in enumerate(macros):
                t0 = time.perf_counter()
                r = m.adjust(inp)
                results[i].append({"slot": int(inp.slot), "wall_ms": (time.perf_counter() - t0) * 1e3,
                                   "timings_ms": r.timings_ms, "info": r.info, "actions": r.actions})
            print(f"slot {inp.slot}: " + "  ".join(f"{results[i][-1]['wall_ms']:.0f}" for i in range(len(macros))) + " ms",
                  file=sys.stderr)
        for m in macros:
            m.close()
    rows = []
    for over, res in zip(variants, results):
        info = [r["info"] for r in res]
        t = [r["timings_ms"] for r in res]
        stops: dict[str, int] = {}
        for i in info:
            stops[i["stop"]] = stops.get(i["stop"], 0) + 1
        rows.append({
            "variant": over, "n": len(res),
            "macro_ms_p50": _med([x["macro_total"] for x in t]), "macro_ms_mean": statistics.fmean(x["macro_total"] for x in t),
            "prompt_eval_ms_p50": _med([x["prompt_eval"] for x in t]), "decode_ms_p50": _med([x["decode"] for x in t]),
            "prompt_tokens_p50": _med([i["prompt_tokens"] for i in info]),
            "generated_tokens_p50": _med([i["generated_tokens"] for i in info]),
            "sampled_tokens_p50": _med([i["sampled_tokens"] for i in info]),
            "decode_steps_p50": _med([i["decode_steps"] for i in info]),
            "accepted": sum(i["accepted"] for i in info), "rejected": sum(i["rejected"] for i in info),
            "invalid_replies": sum(i["invalid_reply"] for i in info), "stops": stops,
        })
    load1 = os.getloadavg()
    hdr = (f"{'variant':<40} {'n':>3} {'macro p50':>10} {'prompt p50':>10} {'decode p50':>10} {'prompt tok':>10} "
           f"{'gen tok':>8} {'sampled':>8} {'steps':>6} {'acc/rej':>8} {'invalid':>7}")
    print(hdr)
    for r in rows:
        name = ",".join(f"{k}={json.dumps(v)}" for k, v in r["variant"].items()) or "(defaults)"
        print(f"{name:<40} {r['n']:>3} {r['macro_ms_p50']:>10.0f} {r['prompt_eval_ms_p50']:>10.0f} {r['decode_ms_p50']:>10.0f} "
              f"{r['prompt_tokens_p50']:>10.0f} {r['generated_tokens_p50']:>8.0f} {r['sampled_tokens_p50']:>8.0f} "
              f"{r['decode_steps_p50']:>6.0f} {r['accepted']:>3}/{r['rejected']:<4} {r['invalid_replies']:>7}")
    print(f"load average (1/5/15 min): before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, "
          f"after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"trace": args.trace, "slots": args.slots, "trajectory": args.trajectory,
                                           "resources": args.resources, "seed": args.seed, "n_threads": cfg.llm.n_threads,
                                           "loadavg_before": load0, "loadavg_after": load1, "rows": rows,
                                           "per_slot": results}, indent=1, default=float) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
