"""Library vs hand-written paths of the I/O layer (architecture issue): message validation
and MCAP reading.

    python benchmarks/io_paths.py [--repeats 200] [--json benchmarks/results/io_paths.json]

* validation of one message: ``fastjsonschema`` (the hot path) vs ``jsonschema`` (the
  reference, Draft 2020-12), for a 50-vehicle and a 500-vehicle ``vehicles`` message;
* reading the dense trace into slots: the ``mcap`` library path (``make_reader`` with the
  project's JSON decoder, used for every intact file) vs the hand-kept record scanner (used
  only when a file is damaged: it resumes past a bad chunk, which the library cannot).

Prints a table and writes JSON; medians of the repeats.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from edgesched.core.config import Config
from edgesched.core.rng import rng
from edgesched.io import messages, trace
from edgesched.io.schemas import dumps, fast_validator, parse_message, validator
from edgesched.model import mobility


def median_us(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(ts)


def vehicles_msg(n: int) -> dict:
    cfg = Config()
    v = mobility.snapshot(mobility.place_vehicles(cfg, rng(3, "bench"), n=n), cfg)
    return json.loads(dumps(messages.vehicles_to_msg(0, 0.0, v)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--trace", default="traces/dense.mcap")
    ap.add_argument("--json", default="benchmarks/results/io_paths.json")
    args = ap.parse_args()
    rows = []
    for n in (50, 500):
        obj = vehicles_msg(n)
        raw = dumps(obj)
        fast, ref = fast_validator("vehicles"), validator("vehicles")
        rows.append({"case": f"validate vehicles, {n} vehicles", "library (fastjsonschema) us": median_us(lambda: fast(obj), args.repeats),
                     "reference (jsonschema) us": median_us(lambda: ref.is_valid(obj), max(10, args.repeats // 10)),
                     "parse_message (decode + validate) us": median_us(lambda: parse_message("vehicles", raw), args.repeats)})

    def read_library() -> int:
        return sum(1 for _ in trace.iter_slots(args.trace))

    def read_scanner() -> int:                         # what a damaged file goes through
        with open(args.trace, "rb") as fh:
            size = Path(args.trace).stat().st_size
            events = list(trace._scan(fh, size))
        dec = trace.JsonDecoderFactory()
        schema_of = {}
        out = []
        for ev in events:
            if ev[0] == "channel":
                schema_of[ev[1]] = trace.name_for_title(ev[3])
            elif ev[0] == "message":
                out.append((*ev, dec.decode(schema_of.get(ev[1]), ev[3])))
        return sum(1 for _ in trace._slots_from_events(iter(out), Config(), None))

    n_slots = read_library()
    assert read_scanner() == n_slots
    reps = max(3, args.repeats // 40)
    lib = median_us(read_library, reps) / 1e3
    scan = median_us(read_scanner, reps) / 1e3
    read = {"trace": args.trace, "slots": n_slots, "library (make_reader + decoder) ms": lib,
            "kept scanner (damaged files) ms": scan, "per slot library us": lib * 1e3 / n_slots}
    print(f"{'case':<34} {'fastjsonschema µs':>18} {'jsonschema µs':>14} {'parse_message µs':>17}")
    for r in rows:
        print(f"{r['case']:<34} {r['library (fastjsonschema) us']:>18.1f} {r['reference (jsonschema) us']:>14.1f} "
              f"{r['parse_message (decode + validate) us']:>17.1f}")
    print(f"\nread {args.trace} ({n_slots} slots): mcap library path {lib:.1f} ms "
          f"({read['per slot library us']:.0f} µs/slot), kept scanner {scan:.1f} ms")
    out = {"validation": rows, "read": read, "python": platform.python_version(), "numpy": np.__version__}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
