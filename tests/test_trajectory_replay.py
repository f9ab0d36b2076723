"""The whole dense trace through the SOCP trajectory stage: every slot is safe (read from the
replay's output file), and masking / fallbacks are reported."""

import json

import numpy as np

from edgesched.apps.replay import run_replay
from edgesched.core.config import Config
from edgesched.core.contracts import StageChoice
from edgesched.io.trace import iter_slots, read_json_mcap


def test_dense_trace_socp_every_slot_safe(tmp_path):
    cfg = Config()
    out = tmp_path / "r.mcap"
    summary = run_replay("traces/dense.mcap", cfg, StageChoice(trajectory="socp", resources="static", macro="none"),
                         seed=0, out=out)
    assert summary["slots"] == 300
    start = next(s for s in iter_slots("traces/dense.mcap", cfg) if not isinstance(s, Exception)).uavs.pos
    prev = start
    u = cfg.uav
    tol = 1e-6
    moved = 0.0
    for item in read_json_mcap(out):
        topic, _, payload = item
        if topic != "assignments":
            continue
        rec = json.loads(payload)
        pos = np.array([[c["x"], c["y"], c["z"]] for c in sorted(rec["uavs"], key=lambda c: c["id"])])
        d = pos[:, None, :2] - pos[None, :, :2]
        dist = np.sqrt((d ** 2).sum(-1)) + np.eye(len(pos)) * 1e9
        assert dist.min() >= u.d_min_m - tol, f"slot {rec['slot']}: UAVs {dist.min():.3f} m apart"
        step_xy = np.hypot(*(pos[:, :2] - prev[:, :2]).T)
        assert step_xy.max() <= u.l_max_h_m + tol, f"slot {rec['slot']}: moved {step_xy.max():.3f} m"
        assert np.abs(pos[:, 2] - prev[:, 2]).max() <= u.l_max_v_m + tol
        assert np.all(pos[:, 0] >= u.x_min_m - tol) and np.all(pos[:, 0] <= u.x_max_m + tol)
        assert np.all(pos[:, 1] >= u.y_min_m - tol) and np.all(pos[:, 1] <= u.y_max_m + tol)
        assert np.all(pos[:, 2] >= u.z_min_m - tol) and np.all(pos[:, 2] <= u.z_max_m + tol)
        moved += step_xy.sum()
        prev = pos
    assert moved > 100.0                         # the UAVs really fly
    assert summary["trajectory_fallbacks"] == 0
    assert summary["latency_ms"]["trajectory"]["n"] == 300 * 5
    hover = run_replay("traces/dense.mcap", cfg, StageChoice(trajectory="hover", resources="static", macro="none"),
                       seed=0, slots=300)
    assert summary["covered_vehicles"] > hover["covered_vehicles"] + 3
    assert summary["coverage_metric"] > hover["coverage_metric"]
