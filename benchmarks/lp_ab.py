"""The offloading solve of this checkout against another revision's, in one process, interleaved.

    python benchmarks/lp_ab.py [--ref 3b076e4] [--fleet 50x5] [--slots 8] [--reps 3]
                               [--loads 50] [--seeds 77] [--json benchmarks/results/lp_ab.json]

``--ref``'s ``edgesched`` package is exported (``git archive``) to a temporary directory and
imported as ``edgesched_ref`` (its imports renamed), so both solvers run in this process on the
same problems, one solve each in turn (a busy machine slows them alike).  Problems: each slot's
first LP of a generated trace (SOCP + uniform resources, ``benchmarks/lp.py``'s ``trace``
problems) per load and seed.  Per side: wall p50 / p99 and CPU p50 of one solve, HiGHS runs and
simplex iterations per solve; and how the answers compare — byte-identical ratios and given-up
sets, on-time tasks and executed objective (``model.queues.simulate``) summed over the problems.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lp import RunCounter, ms, trace_problems  # noqa: E402

from edgesched.core.config import load  # noqa: E402
from edgesched.model.queues import simulate  # noqa: E402
from edgesched.offload.lp import LpOffload  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def export_ref(rev: str, dest: Path) -> None:
    """``rev``'s ``edgesched`` package as ``dest/edgesched_ref`` (imports renamed)."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "edgesched"], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")
    (dest / "edgesched").rename(dest / "edgesched_ref")
    pat = re.compile(r"\bedgesched(?=[.\s])")
    for p in (dest / "edgesched_ref").rglob("*.py"):
        p.write_text(pat.sub("edgesched_ref", p.read_text()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="3b076e4")
    ap.add_argument("--fleet", default="50x5")
    ap.add_argument("--slots", type=int, default=8)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--loads", default="", help="Mb per slot, comma-separated (default: 1 Mb per vehicle)")
    ap.add_argument("--seeds", default="77")
    ap.add_argument("--json", default="benchmarks/results/lp_ab.json")
    args = ap.parse_args()
    v, u = (int(x) for x in args.fleet.split("x"))
    cfg = load(None)
    probs, eff = [], None
    for seed in (int(s) for s in args.seeds.split(",")):
        for load_mb in ([float(x) for x in args.loads.split(",")] if args.loads else [None]):
            p, eff = trace_problems(v, u, args.slots, cfg, load_mb=load_mb, seed=seed)
            probs += p
    with tempfile.TemporaryDirectory() as tmp:
        export_ref(args.ref, Path(tmp))
        sys.path.insert(0, tmp)
        from edgesched_ref.core.config import load as load_ref
        from edgesched_ref.io.generate import effective_config as eff_ref
        from edgesched_ref.offload.lp import LpOffload as LpRef

        ref_cfg = eff_ref(load_ref(None), v, u)
        sides = {"ref": LpRef(ref_cfg), "this": LpOffload(eff)}
        wall = {k: [] for k in sides}
        cpu = {k: [] for k in sides}
        runs = {k: [] for k in sides}
        iters = {k: [] for k in sides}
        answers: dict[str, list] = {k: [] for k in sides}
        for prob, q in probs:
            for k, s in sides.items():                       # warm-up
                s.solve(prob, q)
            for _ in range(args.reps):
                for k, s in sides.items():
                    if s._deadline is not None:
                        s._deadline._node_cache.clear()
                    c0, t0 = time.process_time(), time.perf_counter()
                    s.solve(prob, q)
                    wall[k].append(time.perf_counter() - t0)
                    cpu[k].append(time.process_time() - c0)
            for k, s in sides.items():
                with RunCounter() as rc:
                    sol = s.solve(prob, q)
                runs[k].append(rc.runs)
                iters[k].append(rc.iterations)
                out = simulate(prob, sol.gamma, eff, given_up=sol.given_up)
                answers[k].append((sol.gamma, sol.given_up_mask(), int(out.success.sum()), float(out.objective)))
    same = sum(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(answers["ref"], answers["this"]))
    rows = []
    for k in sides:
        rows.append({"side": k, "rev": args.ref if k == "ref" else "checkout", "problems": len(probs),
                     "p50_ms": ms(wall[k], 50), "p99_ms": ms(wall[k], 99), "cpu_p50_ms": ms(cpu[k], 50),
                     "highs_runs_per_solve": float(np.mean(runs[k])), "simplex_iterations_per_solve": float(np.mean(iters[k])),
                     "on_time": sum(a[2] for a in answers[k]), "objective": sum(a[3] for a in answers[k])})
    print(f"{'side':>6} {'rev':>9} {'p50 ms':>8} {'p99 ms':>8} {'cpu p50':>8} {'runs':>5} {'iters':>6} {'on time':>8} {'objective':>12}")
    for r in rows:
        print(f"{r['side']:>6} {r['rev']:>9} {r['p50_ms']:>8.2f} {r['p99_ms']:>8.2f} {r['cpu_p50_ms']:>8.2f} "
              f"{r['highs_runs_per_solve']:>5.1f} {r['simplex_iterations_per_solve']:>6.0f} {r['on_time']:>8d} {r['objective']:>12.4f}")
    print(f"{len(probs)} problems ({args.fleet}, seeds {args.seeds}, loads {args.loads or '1 Mb/vehicle'}): "
          f"{same} answers byte-identical; CPU p50 ratio {rows[1]['cpu_p50_ms'] / rows[0]['cpu_p50_ms']:.3f}; "
          f"load average {os.getloadavg()[0]:.2f}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows, "identical": same, "loadavg": os.getloadavg(),
                                           "command": " ".join(sys.argv), "args": vars(args)}, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
