"""Replay end to end: determinism, summary keys, bad input, and the load sweep."""

import json
import subprocess
import sys

import numpy as np
import pytest

from edgesched.apps.replay import run_replay
from edgesched.core.config import Config
from edgesched.core.contracts import StageChoice
from edgesched.io.generate import generate_trace
from edgesched.io.trace import read_json_mcap

FAST = StageChoice(trajectory="hover", resources="static", macro="none")
SUMMARY_KEYS = {"slots", "vehicles", "uavs", "success_rate", "mean_delay_s", "mean_normalized_delay", "energy_j",
                "objective", "coverage_metric", "latency_ms", "input_errors"}


def assignments(path):
    return [p for item in read_json_mcap(path) if not isinstance(item, Exception)
            for (topic, _, p) in [item] if topic == "assignments"]


def test_dense_replay_is_deterministic_and_has_summary_keys(tmp_path):
    cfg = Config()
    run_replay("traces/dense.mcap", cfg, FAST, seed=3, slots=40, out=tmp_path / "a.mcap",
               summary_json=tmp_path / "s.json")
    run_replay("traces/dense.mcap", cfg, FAST, seed=3, slots=40, out=tmp_path / "b.mcap")
    a, b = assignments(tmp_path / "a.mcap"), assignments(tmp_path / "b.mcap")
    assert len(a) == 40 and a == b
    # a different seed changes the channel draws, hence the assignments
    run_replay("traces/dense.mcap", cfg, FAST, seed=4, slots=40, out=tmp_path / "c.mcap")
    assert assignments(tmp_path / "c.mcap") != a
    summary = json.loads((tmp_path / "s.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert set(summary["energy_j"]) == {"flight", "compute", "comm"}
    for stage in ("trajectory", "links", "resources", "lp", "slot"):
        assert {"p50", "p99"} <= set(summary["latency_ms"][stage])
    assert summary["slots"] == 40 and summary["vehicles"] == 50 and summary["uavs"] == 5
    assert summary["input_errors"] == 0
    assert 0.0 < summary["success_rate"] < 1.0
    assert summary["config"]["fleet"]["n_vehicles"] == 50       # effective config recorded
    # no timing in the assignments channel
    rec = json.loads(a[0])
    assert "latency_ms" not in json.dumps(rec)


def test_assignment_records_are_consistent(tmp_path):
    cfg = Config()
    run_replay("traces/dense.mcap", cfg, FAST, seed=0, slots=5, out=tmp_path / "a.mcap")
    for payload in assignments(tmp_path / "a.mcap"):
        rec = json.loads(payload)
        n_rb, t_units = rec["grid"]["n_rb"], rec["grid"]["time_units"]
        per_rb = np.zeros(n_rb, int)
        for v in rec["vehicles"]:
            for rb, units in v["cells_v2i"] + v["cells_g2a"]:
                per_rb[rb] += units
        assert per_rb.max() <= t_units                    # no cell with two owners
        for v in rec["vehicles"]:
            g = v["gamma_local"] + v["gamma_uav"] + v["gamma_bs"]
            assert g == pytest.approx(1.0, abs=1e-5)
            if v["size_mb"] > 0:
                assert v["success"] == (v["t_sim_s"] <= 1.0 + 1e-9 and v["outcome"] == "served")
                assert v["outcome"] in ("served", "late", "failed")
                assert v["cells_v2i"], "every active vehicle holds a V2I cell"
            else:
                assert v["success"] is None and v["outcome"] is None
            if v["uav"] is None:
                assert v["gamma_uav"] == 0.0 and not v["cells_g2a"]


def test_grid_and_lp_summary_keys_agree_with_the_records(tmp_path):
    """min_alloc_share from the assignments' cells; the LP predicts what FIFO execution gives;
    accepted_by_kind counts the applied macro actions."""
    cfg = Config()
    choice = StageChoice(trajectory="hover", resources="uniform", macro="heuristic")
    s = run_replay("traces/dense.mcap", cfg, choice, seed=0, slots=8, out=tmp_path / "a.mcap")
    held = at_min = applied = 0
    for payload in assignments(tmp_path / "a.mcap"):
        rec = json.loads(payload)
        for v in rec["vehicles"]:
            for cells in (v["cells_v2i"], v["cells_g2a"]):
                n = sum(units for _, units in cells)
                held += n > 0
                at_min += n == 1
        applied += len(rec["macro"]["actions"])
    assert held > 0 and s["min_alloc_share"] == pytest.approx(at_min / held)
    assert sum(s["accepted_by_kind"].values()) == applied == s["checker"]["accepted"] > 0
    err = s["lp_prediction_error"]
    assert err["n"] == 8 and err["within_1pct"] == 1.0 and err["max"] < 0.01


def test_success_falls_with_load(tmp_path):
    cfg = Config()
    rates = []
    for load in (30, 40, 50):
        path = tmp_path / f"load{load}.mcap"
        generate_trace(path, cfg, slots=25, vehicles=50, uavs=5, loads=[load], seed=900 + load, progress=False)
        rates.append(run_replay(path, cfg, FAST, seed=0)["success_rate"])
    assert rates[0] > rates[1] > rates[2], rates


def _corrupt_copy(src, dst, offset, garbage):
    data = bytearray(open(src, "rb").read())
    data[offset:offset + len(garbage)] = garbage
    open(dst, "wb").write(bytes(data))


def test_truncated_trace_replays_the_good_slots(tmp_path):
    data = open("traces/dense.mcap", "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 3])
    summary = run_replay(cut, Config(), FAST, seed=0, out=tmp_path / "r.mcap")
    assert summary["input_errors"] >= 1 and "truncated" in summary["input_errors_by_kind"]
    assert 0 < summary["slots"] < 300
    assert len(assignments(tmp_path / "r.mcap")) == summary["slots"]


def test_bad_messages_are_counted_and_named(tmp_path):
    """A trace with a negative size, a NaN and a schema break: one line each, the rest replays."""
    from edgesched.io.schemas import dumps
    from edgesched.io.trace import TRACE_TOPICS, JsonMcapWriter

    good = [item for item in read_json_mcap("traces/dense.mcap") if not isinstance(item, Exception)][:30]
    path = tmp_path / "bad.mcap"
    with JsonMcapWriter(str(path), TRACE_TOPICS, validate=False) as w:
        for topic, t_ns, payload in good:
            msg = json.loads(payload)
            if topic == "tasks" and msg["slot"] == 3:
                msg["tasks"][2]["size_mb"] = -1.0
                payload = dumps(msg)
            elif topic == "tasks" and msg["slot"] == 5:
                payload = payload.replace(b'"size_mb":', b'"size_mb":NaN,"x":', 1)
            elif topic == "vehicles" and msg["slot"] == 7:
                del msg["vehicles"][0]["heading"]
                payload = dumps(msg)
            w.write_raw(topic, payload, t_ns)
    proc = subprocess.run([sys.executable, "-m", "edgesched.cli", "replay", str(path), "--trajectory", "hover",
                           "--resources", "static", "--macro", "none", "-q", "--summary-json", str(tmp_path / "s.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 4, proc.stderr            # replayed, but part of the input was bad
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("input error")]
    assert len(lines) == 3
    assert "slot 3" in lines[0] and "tasks[2].size_mb" in lines[0]
    assert "slot 5" in lines[1] and ("[non_finite]" in lines[1] or "[bad_json]" in lines[1])
    assert "slot 7" in lines[2] and "heading" in lines[2]
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["input_errors"] == 3 and summary["slots"] == 7
