"""``edgesched plot trajectories|coverage``: real traces, a real replay, real PNGs."""

from __future__ import annotations

import re

import numpy as np
import pytest
from click.testing import CliRunner

from edgesched.cli import main
from edgesched.core.config import Config
from edgesched.io.generate import generate_trace

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    path = tmp_path_factory.mktemp("traj") / "trace.mcap"
    generate_trace(path, Config(), 12, 50, 5, [40.0], seed=77, progress=False)
    return path


def test_plot_coverage_two_panels_from_a_trace(trace, tmp_path):
    out = tmp_path / "cov.png"
    r = CliRunner().invoke(main, ["plot", "coverage", "--trace", str(trace), "--slot", "6", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == PNG
    fixed, var = re.findall(r"(\d+)/50 vehicles covered, R_t = (-?[\d.]+)", r.output)
    assert "fixed altitude 50 m" in r.output and "variable altitude" in r.output
    assert float(var[1]) > float(fixed[1])          # variable altitude wins R_t on this slot


def test_plot_coverage_is_deterministic(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for out in (a, b):
        r = CliRunner().invoke(main, ["plot", "coverage", "--slot", "2", "--seed", "3", "-o", str(out)])
        assert r.exit_code == 0, r.output
    assert a.read_bytes() == b.read_bytes()


def test_plot_trajectories_from_replay_results(trace, tmp_path):
    from edgesched.apps.replay import run_replay
    from edgesched.core.contracts import StageChoice

    res = tmp_path / "results.mcap"
    run_replay(trace, Config(), StageChoice(trajectory="socp", resources="static", offload="lp", macro="none"),
               out=res)
    out = tmp_path / "traj.png"
    r = CliRunner().invoke(main, ["plot", "trajectories", str(res), "-o", str(out)])   # trace from metadata
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == PNG
    r = CliRunner().invoke(main, ["plot", "trajectories", str(res), "-o", str(out), "--trace",
                                  str(tmp_path / "missing.mcap")])
    assert r.exit_code != 0 and "trace not found" in r.output


def test_plot_trajectories_rejects_a_file_without_assignments(trace, tmp_path):
    r = CliRunner().invoke(main, ["plot", "trajectories", str(trace), "-o", str(tmp_path / "x.png")])
    assert r.exit_code != 0 and "no assignments" in r.output


def test_read_assignments_orders_slots(trace, tmp_path):
    from edgesched.apps.replay import run_replay
    from edgesched.cli.plot import read_assignments
    from edgesched.core.contracts import StageChoice

    res = tmp_path / "r.mcap"
    run_replay(trace, Config(), StageChoice(trajectory="hover", resources="static", offload="lp", macro="none"),
               out=res, slots=4)
    recs, bad = read_assignments(res)
    assert bad == 0 and [r["slot"] for r in recs] == [0, 1, 2, 3]
    assert np.all([len(r["uavs"]) == 5 for r in recs])
