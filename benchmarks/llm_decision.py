"""Latency of the LLM macro decision (restore + prompt evaluation + decoding) on a trace's
failing slots, and the speed of llama.cpp against this CPU's FLOP bound.

    python benchmarks/llm_decision.py [--trace traces/dense.mcap] [--slots N]
        [--variants '|prefix_reuse="restore"|menu_size=4|n_threads=1,adaptive_threads=false']
        [--json benchmarks/results/llm_decision.json] [--plot benchmarks/results/llm_decision.png]

1. **In the pipeline** — the trace is replayed with every default (SOCP, DDPG, LP, LLM), so
   each decision is made between the other stages of its slot, as in ``replay`` and
   ``serve``; the decisions' latencies are the headline figures (p50, p99).
2. **Variants on the same inputs** — the macro-stage inputs of those slots (recorded in a
   replay without adjustment) are decided by each variant (``[llm]`` overrides; the
   default first), each variant in its own process, one after the other (contexts in one
   process share llama.cpp's OpenMP pool and slowed each other 2-3x).
3. **FLOP bound** — the measured float32 GEMM peak here (torch, the engine's thread
   count) over 2 × parameters per token gives the tokens/s a compute-bound evaluation
   could reach; measured prompt-evaluation and decoding speeds are stated as ratios of it.

Replay mode: token budget only, no wall-clock budget.  The load average is recorded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from edgesched.apps.replay import run_replay
from edgesched.core.config import Config, load
from edgesched.core.contracts import StageChoice
from edgesched.macro.facts import slot_facts
from edgesched.macro.llm.cpus import usable_cpus
from edgesched.macro.llm.engine import EngineParams, _Llama
from edgesched.macro.llm.stage import LlmMacro
from edgesched.pipeline import Pipeline, build_stage


class Recorder:
    """The ``none`` macro stage, keeping the inputs of slots with failed tasks."""
    name = "none"

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.inner = build_stage("macro", "none", cfg)
        self.inputs: list[Any] = []

    def adjust(self, inp):
        if slot_facts(inp, self.cfg).failed:
            self.inputs.append(inp)
        return self.inner.adjust(inp)


class Timed:
    """The default LLM stage, keeping each called slot's timings and info."""

    def __init__(self, inner: LlmMacro) -> None:
        self.inner, self.name, self.calls = inner, inner.name, []

    def adjust(self, inp):
        r = self.inner.adjust(inp)
        if "stop" in r.info:
            self.calls.append({"slot": int(inp.slot), "timings_ms": dict(r.timings_ms), "info": dict(r.info)})
        return r

    def observe(self, fb):
        self.inner.observe(fb)

    def write_rationale(self, slot):
        return self.inner.write_rationale(slot)

    def summary(self):
        return self.inner.summary()


def parse_variant(text: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        k, v = part.split("=", 1)
        out[k.strip()] = json.loads(v.strip())
    return out


def _med(xs: list[float]) -> float:
    return float(statistics.median(xs)) if xs else float("nan")


def _p99(xs: list[float]) -> float:
    return float(np.percentile(xs, 99)) if xs else float("nan")


def decision_ms(t: dict[str, float]) -> float:
    """restore + prompt evaluation + decoding (the engine's whole call)."""
    return float(t.get("total", t.get("restore", 0) + t.get("prompt_eval", 0) + t.get("decode", 0)))


_GEMM_CODE = """
import sys, time, torch
threads, n, reps = (int(x) for x in sys.argv[1:4])
torch.set_num_threads(threads)
a, b = torch.randn(n, n), torch.randn(n, n)
for _ in range(2):
    a @ b
ts = []
for _ in range(reps):
    t0 = time.perf_counter(); a @ b; ts.append(time.perf_counter() - t0)
print(2 * n ** 3 / min(ts) / 1e9)
"""


def gemm_peak_gflops(threads: int, n: int = 1024, reps: int = 8) -> float:
    """Peak of a float32 GEMM (torch) with ``threads`` threads, measured in a separate process:
    torch's OpenMP pool, once set to 2 threads here, spins beside llama.cpp's threads and made
    every decode step 3x slower in this process (measured: 46 vs 16 ms per step)."""
    out = subprocess.run([sys.executable, "-c", _GEMM_CODE, str(threads), str(n), str(reps)],
                         check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def model_params(cfg: Config) -> tuple[int, str]:
    m = _Llama(EngineParams.from_config(cfg))
    try:
        return int(m.L.llama_model_n_params(m.model)), m.p.model_path
    finally:
        m.close()


def row(name: str, calls: list[dict[str, Any]], bound_tok_s: float) -> dict[str, Any]:
    t = [c["timings_ms"] for c in calls]
    info = [c["info"] for c in calls]
    dec = [decision_ms(x) for x in t]
    pe_rate = [i["prompt_evaluated"] / (x["prompt_eval"] / 1e3) for i, x in zip(info, t) if x.get("prompt_eval", 0) > 0]
    de_rate = [(i["generated_tokens"] - i["head_tokens"]) / (x["decode"] / 1e3) for i, x in zip(info, t)
               if x.get("decode", 0) > 0 and i["generated_tokens"] > i["head_tokens"]]
    stops: dict[str, int] = {}
    for i in info:
        stops[i["stop"]] = stops.get(i["stop"], 0) + 1
    r = {"variant": name, "n": len(calls), "decision_ms_p50": _med(dec), "decision_ms_p99": _p99(dec),
         "decision_ms_max": max(dec) if dec else float("nan"),
         "restore_ms_p50": _med([x.get("restore", 0) for x in t]), "prompt_eval_ms_p50": _med([x["prompt_eval"] for x in t]),
         "decode_ms_p50": _med([x["decode"] for x in t]),
         "prompt_tokens_p50": _med([i["prompt_tokens"] for i in info]),
         "prompt_tokens_max": max((i["prompt_tokens"] for i in info), default=0),
         "sampled_tokens_p50": _med([i["sampled_tokens"] for i in info]),
         "sampled_tokens_max": max((i["sampled_tokens"] for i in info), default=0),
         "forced_tokens_p50": _med([i["forced_tokens"] for i in info]),
         "prompt_tok_s": _med(pe_rate), "decode_tok_s": _med(de_rate),
         "decided": sum(int(bool(i.get("decided"))) for i in info),
         "accepted": sum(i["accepted"] for i in info), "rejected": sum(i["rejected"] for i in info),
         "invalid_replies": sum(i["invalid_reply"] for i in info), "stops": stops}
    r["prompt_vs_flop_bound"] = r["prompt_tok_s"] / bound_tok_s
    r["decode_vs_flop_bound"] = r["decode_tok_s"] / bound_tok_s
    return r


def variant_worker(over_json: str, inputs_path: str, out_path: str) -> int:
    """Run one variant's LLM stage on the recorded macro inputs (in its own process)."""
    cfg = load(None)
    over = json.loads(over_json)
    v = dataclasses.replace(cfg, llm=dataclasses.replace(cfg.llm, **over))
    inputs = pickle.loads(Path(inputs_path).read_bytes())
    m = LlmMacro(v, mode="replay")
    if not m.ensure_ready():
        raise SystemExit(f"model not ready for {over}: {m.fallback_reason}")
    m.adjust(inputs[0])                              # warm-up call, not counted
    calls = []
    for inp in inputs:
        m.history.clear()                            # the same prompt for every variant
        r = m.adjust(inp)
        if "stop" in r.info:
            calls.append({"slot": int(inp.slot), "timings_ms": dict(r.timings_ms), "info": dict(r.info)})
    m.close()
    Path(out_path).write_text(json.dumps(calls, default=float))
    return 0


def main() -> int:
    if len(sys.argv) == 5 and sys.argv[1] == "--variant-worker":
        return variant_worker(*sys.argv[2:5])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=None)
    ap.add_argument("--variants", default='|prefix_reuse="restore"|menu_size=4|n_threads=1,adaptive_threads=false',
                    help="'|'-separated [llm] overrides; the empty one is the default")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="benchmarks/results/llm_decision.json")
    ap.add_argument("--plot", default="benchmarks/results/llm_decision.png")
    args = ap.parse_args()
    cfg = load(None)
    load0 = os.getloadavg()
    n_params, model_file = model_params(cfg)
    n_thr = int(cfg.llm.n_threads) or usable_cpus()
    peak = {th: gemm_peak_gflops(th) for th in sorted({1, n_thr})}
    bound = peak[n_thr] * 1e9 / (2 * n_params)
    print(f"model {Path(model_file).name}: {n_params / 1e6:.1f} M parameters; GEMM peak "
          + ", ".join(f"{v:.0f} GFLOP/s ({k} thr)" for k, v in peak.items())
          + f" → FLOP bound {bound:.0f} tokens/s at {n_thr} threads", file=sys.stderr)

    # 1. in the pipeline, every default
    choice = StageChoice("socp", "ddpg", "lp", "llm")
    timed = Timed(LlmMacro(cfg, mode="replay"))
    pipe = Pipeline(cfg, choice, seed=args.seed, built={"macro": timed})
    t0 = time.perf_counter()
    summary = run_replay(args.trace, cfg, choice, seed=args.seed, slots=args.slots, pipeline=pipe)
    replay_s = time.perf_counter() - t0
    timed.inner.close()
    rows = [row("in pipeline (defaults)", timed.calls, bound)]
    print(f"in pipeline: {len(timed.calls)} decisions in {summary['slots']} slots, replay {replay_s:.1f} s", file=sys.stderr)

    # 2. variants on recorded inputs
    rec = Recorder(cfg)
    rchoice = StageChoice("socp", "ddpg", "lp", "none")
    run_replay(args.trace, cfg, rchoice, seed=args.seed, slots=args.slots,
               pipeline=Pipeline(cfg, rchoice, seed=args.seed, built={"macro": rec}))
    variants = [parse_variant(v) for v in args.variants.split("|")]
    calls: list[list[dict[str, Any]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "inputs.pkl"
        inputs.write_bytes(pickle.dumps(rec.inputs))
        for i, over in enumerate(variants):
            # one process per variant: llama.cpp contexts of one process share its OpenMP pool,
            # and three of them round-robin made every decode step 2-3x slower (measured)
            out_file = Path(tmp) / f"calls-{i}.json"
            subprocess.run([sys.executable, __file__, "--variant-worker", json.dumps(over), str(inputs), str(out_file)],
                           check=True)
            calls.append(json.loads(out_file.read_text()))
            print(f"variant {over or 'defaults'}: {len(calls[-1])} decisions, p50 "
                  f"{_med([decision_ms(c['timings_ms']) for c in calls[-1]]):.0f} ms", file=sys.stderr)
    for over, cs in zip(variants, calls):
        rows.append(row(",".join(f"{k}={json.dumps(v)}" for k, v in over.items()) or "defaults (same inputs)", cs, bound))
    load1 = os.getloadavg()

    hdr = (f"{'variant':<42} {'n':>3} {'p50 ms':>7} {'p99 ms':>7} {'restore':>7} {'prompt':>7} {'decode':>7} "
           f"{'dyn tok':>7} {'max':>4} {'sampled':>7} {'max':>4} {'pe tok/s':>8} {'× bound':>7} {'dec tok/s':>9} {'decided':>7}")
    print(hdr)
    for r in rows:
        print(f"{r['variant']:<42} {r['n']:>3} {r['decision_ms_p50']:>7.0f} {r['decision_ms_p99']:>7.0f} "
              f"{r['restore_ms_p50']:>7.1f} {r['prompt_eval_ms_p50']:>7.0f} {r['decode_ms_p50']:>7.0f} "
              f"{r['prompt_tokens_p50']:>7.0f} {r['prompt_tokens_max']:>4} {r['sampled_tokens_p50']:>7.0f} "
              f"{r['sampled_tokens_max']:>4} {r['prompt_tok_s']:>8.0f} {r['prompt_vs_flop_bound']:>7.2f} "
              f"{r['decode_tok_s']:>9.0f} {r['decided']:>3}/{r['n']:<3}")
    print(f"FLOP bound {bound:.0f} tok/s ({n_params / 1e6:.1f} M params, GEMM {peak[n_thr]:.0f} GFLOP/s); "
          f"replay of {args.trace} with every default: {replay_s:.1f} s; load average before "
          f"{load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}")
    out = {"trace": args.trace, "slots": summary["slots"], "seed": args.seed, "n_threads": n_thr,
           "model": model_file, "n_params": n_params, "gemm_peak_gflops": peak, "flop_bound_tok_s": bound,
           "replay_s": replay_s, "loadavg_before": load0, "loadavg_after": load1, "rows": rows,
           "in_pipeline": timed.calls, "variants": calls}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")
    plot(rows, [timed.calls] + calls, args.plot)
    print(f"wrote {args.json}, {args.plot}")
    return 0


def plot(rows: list[dict[str, Any]], calls: list[list[dict[str, Any]]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r, cs in zip(rows, calls):
        xs = np.sort([decision_ms(c["timings_ms"]) for c in cs])
        if len(xs):
            ax.step(xs, np.arange(1, len(xs) + 1) / len(xs), where="post", label=f"{r['variant']} (p50 {r['decision_ms_p50']:.0f} ms)")
    for x, lab in ((250, "p50 target"), (500, "p99 target")):
        ax.axvline(x, ls="--", c="grey", lw=0.8)
        ax.text(x, 0.02, lab, rotation=90, va="bottom", ha="right", fontsize=8, color="grey")
    ax.set_xlabel("decision latency, ms (restore + prompt + decode)")
    ax.set_ylabel("fraction of decisions")
    ax.set_title("LLM macro decisions on the trace's failing slots")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
