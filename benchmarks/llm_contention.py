"""The LLM decision when the CPU is shared: 0, 1 and 2 busy neighbours and a real one.

    python benchmarks/llm_contention.py [--trace traces/dense.mcap] [--slots 30]
        [--cases idle,busy1,busy2,sumo,idle@0,busy2@0] [--serve-slots 30] [--serve-cases idle,busy2]
        [--json benchmarks/results/llm_contention.json] [--plot benchmarks/results/llm_contention.png]

1. **Decisions in the pipeline** — for each case, a fresh process replays the trace with every
   default (SOCP, DDPG, LP, LLM; replay mode: token budgets only) while the neighbours run:
   ``busyN`` = N × ``python -c "while True: pass"``, ``sumo`` = ``edgesched simulate`` of
   ``traces/sumo/city.sumocfg`` at full speed, restarted when it ends.  Per LLM call: the
   decision's wall time (restore + prompt evaluation + decoding, the engine's whole call),
   the worker thread's CPU time, the threads the engine chose, and the rationale written
   after the slot (its wall time, complete or not).  ``@N`` after a case: the decision
   process at nice N; without it, at the systemd unit's ``Nice=`` (``systemd/edgesched.service``;
   as root the process renices itself, otherwise the neighbours run at +|Nice| instead, the
   same CFS weight ratio).  The measured process runs in its own session and, where the
   kernel's autogroup is on, that session's nice is set to N too (``own_session``): with
   autogroup a process's nice only counts inside its session, and each neighbour has its own.  The p50 / p99 of each case and its ratio to the idle case of the
   same priority in this run are printed.
2. **Serve over the bus** — ``edgesched serve`` (the unit's Nice=) with the neighbours, the
   trace played at its real rate (one slot per second, ``replay --publish``): the share of
   LLM-called slots the model decided within the wall budget, the fallbacks, the slots
   published after ``bus.publish_deadline_ms`` (status ``late_slots``), the complete rationales.

Neighbours are started before the measured process and stopped after it.  One command; the
lead re-runs it on an idle machine (the ``idle`` case is only idle then).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np
from _procs import EXE, free_tcp_port, wait_ready  # noqa: E402 (benchmarks/ is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
UNIT = ROOT / "systemd" / "edgesched.service"
SUMO_CFG = ROOT / "traces" / "sumo" / "city.sumocfg"


def unit_nice(path: Path = UNIT) -> int:
    m = re.search(r"^Nice=(-?\d+)", path.read_text(), re.M)
    return int(m.group(1)) if m else 0


def can_renice(n: int) -> bool:
    return n >= os.nice(0) or os.geteuid() == 0


AUTOGROUP = Path("/proc/sys/kernel/sched_autogroup_enabled")


def autogroup_on() -> bool:
    try:
        return AUTOGROUP.read_text().strip() == "1"
    except OSError:
        return False


def own_session(nice: int):  # type: ignore[no-untyped-def]
    """A ``preexec_fn``: the measured process in its own session at ``nice``.

    With the kernel's autogroup on (``sched_autogroup_enabled = 1``), CFS first shares the CPU
    between *sessions* (each ``setsid`` is a group, the neighbours are started in their own) and
    a process's nice counts only inside its session: renicing the decision process alone then
    changes nothing against the neighbours.  So the process gets its own session and that
    session's nice too (``/proc/self/autogroup``, root only) — what systemd gives the unit: its
    own cgroup (weighed against other services by ``CPUWeight=``), its threads at ``Nice=``."""
    def pre() -> None:
        os.setsid()
        if nice and autogroup_on():
            try:
                Path("/proc/self/autogroup").write_text(str(nice))
            except OSError:
                pass
    return pre


def autogroup_nice(pid: int) -> int | None:
    """The nice of process ``pid``'s autogroup (None without autogroup)."""
    try:
        m = re.search(r"nice (-?\d+)", Path(f"/proc/{pid}/autogroup").read_text())
        return int(m.group(1)) if m else None
    except OSError:
        return None


# ------------------------------------------------------------------ neighbours
class Neighbours:
    """``kind`` = busyN | sumo | idle; processes at ``nice`` (their own)."""

    def __init__(self, kind: str, nice: int, tmp: Path) -> None:
        self.kind, self.nice, self.tmp = kind, nice, tmp
        self.procs: list[subprocess.Popen] = []

    def _spawn(self, args: list[str]) -> subprocess.Popen:
        pre = ["nice", "-n", str(self.nice)] if self.nice else []
        p = subprocess.Popen([*pre, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append(p)
        return p

    def __enter__(self) -> "Neighbours":
        if self.kind.startswith("busy"):
            for _ in range(int(self.kind[4:])):
                self._spawn([sys.executable, "-c", "while True: pass"])
        elif self.kind == "sumo":
            out = self.tmp / "neighbour-sumo.mcap"
            loop = f"while true; do {EXE} simulate --sumo {SUMO_CFG} --out {out} -q; done"
            self._spawn(["bash", "-c", loop])
        time.sleep(1.0)
        return self

    def __exit__(self, *exc: Any) -> None:
        for p in self.procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)      # our own process groups only
            except ProcessLookupError:
                pass
        for p in self.procs:
            p.wait(10)


# ------------------------------------------------------------------ 1. decisions in the pipeline
def decision_worker(trace: str, slots: int, out_path: str, nice: int) -> int:
    """Replay ``trace`` with every default (run in its own process at ``nice``)."""
    if nice:
        os.nice(nice - os.nice(0))
    from edgesched.apps.replay import run_replay
    from edgesched.core.config import load
    from edgesched.core.contracts import StageChoice
    from edgesched.macro.llm.stage import LlmMacro
    from edgesched.pipeline import Pipeline

    cfg = load(None)

    class Timed(LlmMacro):
        """The default LLM stage, keeping each called slot's timings, info and rationale time."""

        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            self.calls: list[dict[str, Any]] = []

        def adjust(self, inp):  # type: ignore[no-untyped-def]
            r = super().adjust(inp)
            if "stop" in r.info:
                self.calls.append({"slot": int(inp.slot), "timings_ms": dict(r.timings_ms),
                                   "info": {k: v for k, v in r.info.items() if k != "by_reason"}})
            return r

        def write_rationale(self, slot):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            fut = super().write_rationale(slot)
            if fut is not None:
                body = fut.result()
                for c in self.calls:
                    if c["slot"] == slot:
                        c["rationale_ms"] = (time.perf_counter() - t0) * 1e3
                        c["rationale_complete"] = bool(body["complete"])
                done: Any = type(fut)()
                done.set_result(body)
                return done
            return None

    choice = StageChoice("socp", "ddpg", "lp", "llm")
    macro = Timed(cfg, mode="replay")
    if not macro.ensure_ready():
        raise SystemExit(f"model not ready: {macro.fallback_reason}")
    pipe = Pipeline(cfg, choice, seed=0, built={"macro": macro})
    t0 = time.perf_counter()
    c0 = time.process_time()
    summary = run_replay(trace, cfg, choice, seed=0, slots=slots, pipeline=pipe)
    res = {"calls": macro.calls, "replay_s": time.perf_counter() - t0, "process_cpu_s": time.process_time() - c0,
           "slots": summary["slots"], "macro_llm": summary.get("macro_llm"), "nice": os.nice(0),
           "autogroup_nice": autogroup_nice(os.getpid()),
           "objective": summary.get("objective"), "success_rate": summary.get("success_rate")}
    macro.close()
    Path(out_path).write_text(json.dumps(res, default=float))
    return 0


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def decision_row(case: str, res: dict[str, Any]) -> dict[str, Any]:
    calls = res["calls"]
    dec = [c["timings_ms"]["total"] for c in calls]
    cpu = [c["timings_ms"].get("cpu", float("nan")) for c in calls]
    rat = [c["rationale_ms"] for c in calls if "rationale_ms" in c]
    threads: dict[str, int] = {}
    for c in calls:
        key = str(int(c["timings_ms"].get("threads", 0)))
        threads[key] = threads.get(key, 0) + 1
    stage = (res.get("macro_llm") or {}).get("threads") or threads
    return {"case": case, "nice": res["nice"], "n": len(calls), "decision_ms_p50": _pct(dec, 50), "decision_ms_p99": _pct(dec, 99),
            "decision_ms_max": max(dec) if dec else float("nan"), "cpu_ms_p50": _pct(cpu, 50),
            "prompt_tokens_p50": _pct([c["info"]["prompt_evaluated"] for c in calls], 50),
            "decode_steps_p50": _pct([c["info"]["decode_steps"] for c in calls], 50),
            "sampled_p50": _pct([c["info"]["sampled_tokens"] for c in calls], 50),
            "rationale_ms_p50": _pct(rat, 50), "rationale_complete": sum(int(c.get("rationale_complete", 0)) for c in calls),
            "decided": sum(int(bool(c["info"].get("decided"))) for c in calls), "threads": stage,
            "replay_s": res["replay_s"], "objective": res.get("objective")}


def run_decisions(case: str, trace: str, slots: int, tmp: Path, default_nice: int) -> dict[str, Any]:
    kind, _, at = case.partition("@")
    nice = int(at) if at else default_nice
    own, theirs = (nice, 0) if can_renice(nice) else (0, -nice)
    out = tmp / f"decisions-{case}.json"
    with Neighbours(kind, theirs, tmp):
        subprocess.run([sys.executable, __file__, "--decision-worker", trace, str(slots), str(out), str(own)],
                       check=True, cwd=ROOT, preexec_fn=own_session(own))
    res = json.loads(out.read_text())
    row = decision_row(case, res)
    row.update({"neighbours": kind, "decision_nice": own, "neighbour_nice": theirs, "priority": nice,
                "autogroup_nice": res.get("autogroup_nice")})
    return {"row": row, "calls": res["calls"]}


# ------------------------------------------------------------------ 2. serve over the bus
def run_serve(case: str, trace: str, slots: int, tmp: Path, default_nice: int) -> dict[str, Any]:
    kind, _, at = case.partition("@")
    nice = int(at) if at else default_nice
    own, theirs = (nice, 0) if can_renice(nice) else (0, -nice)
    port = free_tcp_port()
    ep = f"tcp/127.0.0.1:{port}"
    d = tmp / f"serve-{case}"
    d.mkdir(exist_ok=True)
    addr = f"@edgesched-bench-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + addr[1:])
    pre = ["nice", "-n", str(own)] if own else []
    with Neighbours(kind, theirs, tmp):
        serve = subprocess.Popen([*pre, EXE, "serve", "--listen", ep, "--summary-json", str(d / "serve.json"),
                                  "--out", str(d / "served.mcap"), "--max-slots", str(slots), "--quiet"],
                                 env={**os.environ, "NOTIFY_SOCKET": addr}, stdin=subprocess.DEVNULL,
                                 preexec_fn=own_session(own),
                                 stdout=open(d / "serve.out", "w"), stderr=open(d / "serve.err", "w"))
        try:
            wait_ready(sock, serve, 900.0, "serve")
            pub = subprocess.run([EXE, "replay", trace, "--publish", "--slots", str(slots), "--connect", ep, "-q",
                                  "--summary-json", str(d / "publish.json")], capture_output=True, text=True, cwd=ROOT)
            serve.wait(120)
        finally:
            if serve.poll() is None:
                serve.send_signal(signal.SIGTERM)
                serve.wait(60)
            sock.close()
    sj = json.loads((d / "serve.json").read_text())
    llm = sj.get("macro_llm") or {}
    by = llm.get("decided_by") or {}
    called = by.get("llm", 0) + by.get("heuristic", 0)
    st = sj.get("status") or {}
    return {"case": case, "neighbours": kind, "priority": nice, "slots": sj.get("slots"), "llm_called": called,
            "llm_decided": by.get("llm", 0), "llm_decided_share": by.get("llm", 0) / called if called else None,
            "fallback_reasons": llm.get("fallback_reasons"), "abandoned": llm.get("abandoned"),
            "late_slots": st.get("late_slots"), "rationales_complete": llm.get("complete"),
            "rationales": llm.get("rationales"), "rationale_stops": llm.get("rationale_stops"),
            "threads": llm.get("threads"), "publish_rc": pub.returncode,
            "last_slot_total_ms": (st.get("last_slot") or {}).get("total_ms")}


# ------------------------------------------------------------------ main
def plot(rows: list[dict[str, Any]], calls: list[list[dict[str, Any]]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for r, cs in zip(rows, calls):
        xs = np.sort([c["timings_ms"]["total"] for c in cs])
        if len(xs):
            a.step(xs, np.arange(1, len(xs) + 1) / len(xs), where="post",
                   label=f"{r['case']} (p50 {r['decision_ms_p50']:.0f}, p99 {r['decision_ms_p99']:.0f} ms)")
    a.set_xscale("log")
    a.set_xlabel("decision latency, ms (restore + prompt + decode)")
    a.set_ylabel("fraction of decisions")
    a.legend(fontsize=7, loc="lower right")
    a.grid(alpha=0.3, which="both")
    names = [r["case"] for r in rows]
    x = np.arange(len(rows))
    b.bar(x - 0.2, [r["decision_ms_p50"] for r in rows], 0.4, label="wall p50")
    b.bar(x + 0.2, [r["cpu_ms_p50"] for r in rows], 0.4, label="worker CPU p50")
    b.set_xticks(x, names, rotation=30, fontsize=8)
    b.set_ylabel("ms")
    b.legend(fontsize=8)
    b.grid(alpha=0.3, axis="y")
    fig.suptitle("LLM decisions on a shared CPU (dense, every default)")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    if len(sys.argv) == 6 and sys.argv[1] == "--decision-worker":
        return decision_worker(sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--slots", type=int, default=30)
    ap.add_argument("--cases", default="idle,busy1,busy2,sumo,idle@0,busy2@0",
                    help="idle | busyN | sumo, optionally @nice (default: the unit's Nice=)")
    ap.add_argument("--serve-slots", type=int, default=30)
    ap.add_argument("--serve-cases", default="idle,busy2", help="'' to skip serve")
    ap.add_argument("--json", default="benchmarks/results/llm_contention.json")
    ap.add_argument("--plot", default="benchmarks/results/llm_contention.png")
    args = ap.parse_args()
    nice = unit_nice()
    load0 = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="llm_contention_"))
    rows, calls = [], []
    for case in [c.strip() for c in args.cases.split(",") if c.strip()]:
        r = run_decisions(case, args.trace, args.slots, tmp, nice)
        rows.append(r["row"])
        calls.append(r["calls"])
        print(f"{case}: {r['row']['n']} decisions, p50 {r['row']['decision_ms_p50']:.0f} ms, "
              f"p99 {r['row']['decision_ms_p99']:.0f} ms, threads {r['row']['threads']}", file=sys.stderr)
    idle = {r["priority"]: r for r in rows if r["neighbours"] == "idle"}
    for r in rows:
        base = idle.get(r["priority"])
        r["p50_vs_idle"] = r["decision_ms_p50"] / base["decision_ms_p50"] if base else None
        r["p99_vs_idle"] = r["decision_ms_p99"] / base["decision_ms_p99"] if base else None
    serve_rows = []
    for case in [c.strip() for c in args.serve_cases.split(",") if c.strip()]:
        serve_rows.append(run_serve(case, args.trace, args.serve_slots, tmp, nice))
        print(f"serve {case}: {serve_rows[-1]}", file=sys.stderr)
    load1 = os.getloadavg()
    print(f"LLM decisions in the pipeline, {args.trace}, {args.slots} slots, every default; unit Nice={nice}; "
          f"load average before {load0[0]:.2f}, after {load1[0]:.2f}")
    print(f"{'case':<10} {'nice':>4} {'n':>3} {'p50 ms':>7} {'p99 ms':>7} {'×idle50':>7} {'×idle99':>7} {'cpu p50':>7} "
          f"{'prompt':>6} {'steps':>5} {'rat. ms':>7} {'rat.ok':>6} {'threads':<14}")
    for r in rows:
        f = lambda v: f"{v:7.2f}" if isinstance(v, float) else f"{'-':>7}"  # noqa: E731
        print(f"{r['case']:<10} {r['priority']:>4} {r['n']:>3} {r['decision_ms_p50']:>7.0f} {r['decision_ms_p99']:>7.0f} "
              f"{f(r['p50_vs_idle'])} {f(r['p99_vs_idle'])} {r['cpu_ms_p50']:>7.0f} {r['prompt_tokens_p50']:>6.0f} "
              f"{r['decode_steps_p50']:>5.0f} {r['rationale_ms_p50']:>7.0f} {r['rationale_complete']:>3}/{r['n']:<3} "
              f"{json.dumps(r['threads']):<14}")
    if serve_rows:
        print(f"serve over the bus, {args.serve_slots} slots at the trace's rate (1 slot/s), unit Nice={nice}")
        print(f"{'case':<10} {'called':>6} {'by LLM':>6} {'share':>6} {'late':>4} {'rationales ok':>13} fallbacks")
        for s in serve_rows:
            share = f"{100 * s['llm_decided_share']:.0f} %" if s["llm_decided_share"] is not None else "-"
            print(f"{s['case']:<10} {s['llm_called']:>6} {s['llm_decided']:>6} {share:>6} {s['late_slots']!s:>4} "
                  f"{s['rationales_complete']!s:>5}/{s['rationales']!s:<7} {s['fallback_reasons'] or 'none'}")
    out = {"trace": args.trace, "slots": args.slots, "unit_nice": nice, "cpus": os.cpu_count(),
           "loadavg_before": load0, "loadavg_after": load1, "rows": rows, "serve": serve_rows,
           "calls": dict(zip([r["case"] for r in rows], calls))}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")
    if rows:
        plot(rows, calls, args.plot)
    print(f"wrote {args.json}, {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
