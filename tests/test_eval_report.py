"""The eval report is honest: its "why" sentences follow the config the cells ran with and the
measured facts (flip ``compute.overflow`` and the text follows), and every check's label names
exactly the loads it tests."""

import json
import re

import pytest
from click.testing import CliRunner

from edgesched.cli import main
from edgesched.core.config import load
from edgesched.eval.checks import fmt_loads, paper_checks
from edgesched.eval.methods import METHODS, parse_methods
from edgesched.eval.results import read_csv

PAIR = "socp+static+lp+none,socp+static+maddpg+none"


def _run(tmp_path, name, *sets):
    out = tmp_path / name
    args = ["eval", "--loads", "55", "--seeds", "1", "--slots", "2", "--no-progress", "--report", "--no-alloc-views",
            "--methods", PAIR, "-o", str(out), "--artifacts", str(tmp_path / "art"), "--set", "eval.seed_base=5100"]
    for s in sets:
        args += ["--set", s]
    r = CliRunner().invoke(main, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    checks = json.loads((out / "summary.json").read_text())["checks"]
    why = next(c["why"] for c in checks if c["name"].startswith("LP offloading beats MADDPG"))
    return read_csv(out / "results.csv"), why, (out / "report.md").read_text()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("honest")
    return {"drop": _run(tmp, "drop"), "queue": _run(tmp, "queue", "compute.overflow=queue", "eval.bound=false")}


def test_why_follows_compute_overflow(runs):
    rows, why, report = runs["drop"]
    maddpg = next(r for r in rows if r["offload"] == "maddpg")
    assert all(r["overflow"] == "drop" for r in rows)
    assert "compute.overflow = drop" in why and "queued, not lost" not in why
    # the dropped Mb it quotes are the measured ones
    assert f"{maddpg['dropped_bs_mb']:.2f} and {maddpg['dropped_uav_mb']:.2f} Mb (MADDPG)" in why
    assert maddpg["dropped_bs_mb"] + maddpg["dropped_uav_mb"] > 0      # MADDPG ignores the capacities: drops here
    assert "## Gap to the upper bound" in report and "compute.overflow = drop" in report
    for r in rows:
        assert r["bound_success_rate"] >= max(r["success_rate"], r["guided_success_rate"])
        assert r["bound_served_bit_share"] >= max(r["served_bit_share"], r["guided_served_bit_share"])

    rows, why, report = runs["queue"]
    assert all(r["overflow"] == "queue" for r in rows)
    assert all(r["dropped_bs_mb"] == 0 and r["dropped_uav_mb"] == 0 and r["failed_dropped"] == 0 for r in rows)
    assert "compute.overflow = queue" in why and "no node drops anything" in why
    assert "drop" not in why.replace("no node drops anything", "")
    # no bound in this run: no bound table, empty bound columns (not zeros)
    assert "## Gap to the upper bound" not in report
    assert all(r["bound_success_rate"] is None for r in rows)


def _row(method, load, seed, success, delay, rt, obj=1.0):
    return {"method": method, "load_mb": load, "seed": seed, "success_rate": success, "mean_delay_s": delay,
            "objective": obj, "coverage_metric": rt, "weighted_energy": 1.0, "energy_flight_j": 1.0,
            "energy_compute_j": 1.0, "energy_comm_j": 1.0}


@pytest.mark.parametrize("loads", [[30.0, 40.0, 50.0, 60.0], [30.0, 45.0], [50.0], [35.0, 45.0, 50.0, 70.0]])
def test_every_label_names_exactly_the_loads_it_tests(loads):
    names = ("proposed", "drl-resource", "heuristic-macro", "madqn-traj", "full-madrl", "maddpg-task")
    methods = {k: METHODS[k] for k in names}
    rows = [_row(m, L, 1000, 0.9 - 0.01 * L / 10 - 0.01 * i, 0.5, 20, obj=10 + i) for i, m in enumerate(names)
            for L in loads]
    checks = paper_checks(rows, methods, loads, cfg=load())
    seen = 0
    for c in checks:
        m = re.search(r" at ((?:[\d.]+, )*[\d.]+(?: and [\d.]+)? Mb)", c["name"])
        if not m or c["status"] == "n/a":
            continue
        named = [float(x) for x in re.findall(r"[\d.]+", m.group(1))]
        tested = sorted({float(x) for x in re.findall(r"(?:^|; |: )([\d.]+) Mb", c["detail"])})
        assert named == tested, (c["name"], c["detail"])
        seen += 1
    assert seen >= 3
    best = next(c for c in checks if c["name"].startswith("Proposed has the highest success rate"))
    high = [L for L in loads if L >= 45]
    assert best["name"].endswith(fmt_loads(high)) if high else best["status"] == "n/a"


def test_sensing_sentence_only_with_local_sensing():
    methods = {k: METHODS[k] for k in ("drl-resource", "madqn-traj")}
    rows = [_row(m, 30.0, 1000, 0.9, 0.5, rt) for m, rt in (("drl-resource", 25), ("madqn-traj", 20))]
    per_slot = [{"method": m, "covered_vehicles": c, "altitude_sum_m": h, "e_flight_j": 1.0}
                for m, c, h in (("drl-resource", 40, 400), ("madqn-traj", 38, 490))]
    for sensing, present in (("cell", False), ("local", True)):
        cfg = load(overrides=[f"socp.sensing={sensing}"])
        c = next(c for c in paper_checks(rows, methods, [30.0], per_slot, 0.0, cfg=cfg, sensing=(70.0, 45.0))
                 if c["name"].startswith("SOCP beats MADQN"))
        assert ("socp.sensing = local" in c["why"]) is present
        assert "MADQN keeps the fleet at Σh = 490 m" in c["why"]


def test_the_shipped_pipeline_is_judged_against_the_baselines_not_our_own_variant():
    """heuristic-macro (ours) is not a baseline: the check passes when proposed and drl-resource beat
    every baseline, whatever heuristic-macro does, and names the cell that misses."""
    methods = parse_methods("proposed,drl-resource,heuristic-macro,madqn-traj,socp+uniform+lp+none")

    def check(madqn_obj):
        res = {"proposed": (0.9, 10.0), "drl-resource": (0.9, 10.5), "heuristic-macro": (0.95, 9.0),
               "madqn-traj": (0.85, madqn_obj), "socp+uniform+lp+none": (0.88, 11.0)}
        rows = [_row(m, 50.0, 1000, s, 0.5, 20, obj=o) for m, (s, o) in res.items()]
        return next(c for c in paper_checks(rows, methods, [50.0], cfg=load())
                    if "highest success and lowest objective" in c["name"])

    ok = check(12.0)
    assert ok["status"] == "pass" and "heuristic-macro" not in ok["others"] and "but heuristic-macro" in ok["name"]
    bad = check(10.2)                      # madqn-traj beats drl-resource (10.5) on objective, not proposed (10.0)
    assert bad["status"] == "fail"
    assert "NOT MET: 50 Mb drl-resource" in bad["detail"] and "NOT MET: 50 Mb proposed" not in bad["detail"]
