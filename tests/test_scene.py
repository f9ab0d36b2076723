"""Foxglove scenes: the assignments adapter, the scene of a slot, results files (schema of the
SDK, mcap round trip, stable ids, determinism, the off switch), ``plot scene``, the record tap,
the layout."""

from __future__ import annotations

import copy
import json
from collections import Counter

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap.writer import Writer

from edgesched.apps.replay import run_replay
from edgesched.cli import main as cli_main
from edgesched.core.config import Config, ConfigError, load
from edgesched.core.contracts import StageChoice
from edgesched.io.schemas import dumps
from edgesched.io.trace import iter_slots, read_json_mcap
from edgesched.viz import fxschema
from edgesched.viz.assignments_view import Grid, grid_of, link_shares, outcome_of
from edgesched.viz.scene import (
    SCENE_TOPIC,
    TRANSFORMS_TOPIC,
    UavStarts,
    build_scene,
    frame_from_input,
    link_width,
    positions,
)
from edgesched.viz.scene_file import SceneTap, read_scenes, scene_slot

FAST = StageChoice(trajectory="socp", resources="static", macro="heuristic")
TRACE = "traces/dense.mcap"
N = 6


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results file of the in-process replay (scenes on, the default) and the slot inputs."""
    out = tmp_path_factory.mktemp("scene") / "r.mcap"
    run_replay(TRACE, Config(), FAST, seed=0, slots=N, out=out)
    inputs = [s for s, _ in zip(iter_slots(TRACE), range(N))]
    return out, inputs


def _records(path, topic):
    return [json.loads(d) for item in read_json_mcap(path) if not isinstance(item, Exception)
            for (t, _, d) in [item] if t == topic]


def _colour(entity):
    c = entity["cubes"][0]["color"]
    return tuple(round(c[k], 6) for k in ("r", "g", "b", "a"))


def _rgba_tuple(h, a=1.0):
    h = h.lstrip("#")
    return tuple(round(x, 6) for x in (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255, a))


# ------------------------------------------------------------------ the adapter
def test_adapter_reads_the_frequency_only_and_the_grid_formats():
    g = Grid(55, 1)
    old = {"rbs_v2i": [0, 3, 7], "rbs_g2a": [], "success": True, "t_sim_s": 0.4}
    assert link_shares(old, g) == {"v2i": pytest.approx(3 / 55), "g2a": 0.0}
    assert outcome_of(old) == "served"
    assert outcome_of({**old, "success": False, "t_sim_s": 1.7}) == "late"
    assert outcome_of({**old, "success": False, "t_sim_s": 1e9}) == "failed"      # could not run (capped inf)
    assert outcome_of({**old, "success": None}) is None
    new = {"cells_v2i": [[0, 4], [3, 10]], "cells_g2a": [[9, 2]], "outcome": "late", "success": False}
    g10 = grid_of({"grid": {"n_rb": 55, "time_units": 10}}, Config())
    assert g10 == Grid(55, 10)
    assert link_shares(new, g10) == {"v2i": pytest.approx(14 / 550), "g2a": pytest.approx(2 / 550)}
    assert outcome_of(new) == "late"
    assert outcome_of({**new, "outcome": "failed"}) == "failed" and outcome_of({**new, "outcome": None}) is None
    assert grid_of({}, Config()) == Grid(Config().channel.n_rb, 1)


def test_link_width_grows_with_the_share_and_saturates():
    cfg = Config()
    lo, hi = cfg.viz.link_width_m
    assert link_width(0.0, cfg) == lo and link_width(1.0, cfg) == hi
    assert lo < link_width(cfg.viz.link_full_share / 2, cfg) < hi


# ------------------------------------------------------------------ the scene of a slot
def _one_slot():
    from edgesched.pipeline import Pipeline

    cfg = Config()
    inp = next(iter(iter_slots(TRACE, cfg)))
    res = Pipeline(cfg, FAST).run_slot(inp)
    return cfg, inp, res


def _entities(scene):
    return {e["id"]: e for e in fxschema.decode(fxschema.SCENE_UPDATE, scene.update.encode())["entities"]}


@pytest.mark.parametrize("fmt", ["frequency-only", "grid"])
def test_a_failed_task_s_vehicle_is_drawn_with_the_failure_colour(fmt):
    cfg, inp, res = _one_slot()
    rec = copy.deepcopy(res.assignments)
    active = [v for v in rec["vehicles"] if outcome_of(v) is not None]
    victim, late, served = active[0], active[1], active[2]
    # mark them through the record format; which outcome they carry is read back by the adapter
    if fmt == "frequency-only":                    # an older (v1) record: RB lists and success only
        rec.pop("grid", None)
        for v in rec["vehicles"]:
            v["rbs_v2i"] = [rb for rb, _ in v.pop("cells_v2i")]
            v["rbs_g2a"] = [rb for rb, _ in v.pop("cells_g2a")]
            v.pop("outcome", None)
        victim.update(success=False, t_sim_s=1e9)
        late.update(success=False, t_sim_s=1.5)
        served.update(success=True, t_sim_s=0.5)
    else:                                          # the current (v2) record
        victim["outcome"], late["outcome"], served["outcome"] = "failed", "late", "served"
    assert [outcome_of(v) for v in (victim, late, served)] == ["failed", "late", "served"]
    ents = _entities(build_scene(frame_from_input(inp), rec, res.metrics, cfg))
    v = cfg.viz
    assert _colour(ents[f"vehicle/{victim['id']}"]) == _rgba_tuple(v.colour_failed)
    assert _colour(ents[f"vehicle/{late['id']}"]) == _rgba_tuple(v.colour_late)
    assert _colour(ents[f"vehicle/{served['id']}"]) == _rgba_tuple(v.colour_served)
    meta = {kv["key"]: kv["value"] for kv in ents[f"vehicle/{victim['id']}"]["metadata"]}
    assert meta["outcome"] == "failed"
    idle = [x for x in rec["vehicles"] if outcome_of(x) is None]
    assert idle and _colour(ents[f"vehicle/{idle[0]['id']}"]) == _rgba_tuple(v.colour_idle)
    # the colours of the four outcomes differ: the failure colour says failed, nothing else
    assert len({v.colour_failed, v.colour_late, v.colour_served, v.colour_idle}) == 4


def test_scene_geometry_follows_the_record():
    cfg, inp, res = _one_slot()
    rec = res.assignments
    ents = _entities(build_scene(frame_from_input(inp), rec, res.metrics, cfg))
    tan = np.tan(np.radians(cfg.uav.theta_max_deg))
    for u in rec["uavs"]:
        disc = ents[f"coverage/{u['id']}"]["cylinders"][0]
        assert disc["size"]["x"] == pytest.approx(2 * u["z"] * tan)                 # radius z · tan θ_max
        assert (disc["pose"]["position"]["x"], disc["pose"]["position"]["y"]) == pytest.approx((u["x"], u["y"]))
        body = ents[f"uav/{u['id']}"]["spheres"][0]["pose"]["position"]
        start = inp.uavs.pos[list(inp.uavs.ids).index(u["id"])]
        assert (body["x"], body["y"], body["z"]) == pytest.approx(tuple(start))      # where it is at the slot's start
    by_id = {v["id"]: v for v in rec["vehicles"]}
    grid = grid_of(rec, cfg)
    n_links = 0
    for vid, v in by_id.items():
        lines = ents[f"vehicle/{vid}"]["lines"]
        sh = link_shares(v, grid)
        expect = [s for s in ("v2i", "g2a") if sh[s] > 0 and (s == "v2i" or v["uav"] is not None)]
        assert len(lines) == len(expect)
        for line, s in zip(lines, expect):
            assert line["thickness"] == pytest.approx(link_width(sh[s], cfg))
            end = line["points"][1]
            if s == "v2i":
                assert (end["x"], end["y"], end["z"]) == pytest.approx((cfg.area.bs_x_m, cfg.area.bs_y_m,
                                                                       cfg.area.bs_height_m))
            else:
                u = next(u for u in rec["uavs"] if u["id"] == v["uav"])
                assert (end["x"], end["y"], end["z"]) == pytest.approx((u["x"], u["y"], u["z"]))
        n_links += len(lines)
    assert n_links > 0


def test_uav_starts():
    s = UavStarts("commanded")
    rec1 = {"uavs": [{"id": 1, "x": 10.0, "y": 0.0, "z": 60.0}]}
    assert s.next({1: (0.0, 0.0, 60.0)}, rec1) == {1: (0.0, 0.0, 60.0)}     # first slot: the input
    assert s.next({1: (99.0, 0.0, 60.0)}, rec1) == {1: (10.0, 0.0, 60.0)}   # then the previous command
    r = UavStarts("reported")
    r.next({1: (0.0, 0.0, 60.0)}, rec1)
    assert r.next({1: (5.0, 0.0, 60.0)}, rec1) == {1: (5.0, 0.0, 60.0)}     # the report wins
    with pytest.raises(ValueError):
        UavStarts("other")


# ------------------------------------------------------------------ results files
def test_every_scene_message_validates_against_the_sdk_schema_and_round_trips_through_mcap(results, tmp_path):
    path, _ = results
    seen = Counter()
    copies = tmp_path / "copy.mcap"
    with open(path, "rb") as fh, open(copies, "wb") as out:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert {SCENE_TOPIC, TRANSFORMS_TOPIC, "assignments", "metrics"} <= set(topics)
        w = Writer(out)
        w.start()
        ids = {}
        for topic, schema_name in ((SCENE_TOPIC, fxschema.SCENE_UPDATE), (TRANSFORMS_TOPIC, fxschema.FRAME_TRANSFORMS)):
            ch = topics[topic]
            sch = summary.schemas[ch.schema_id]
            assert sch.name == schema_name
            fxschema.check_channel(sch.name, sch.encoding, sch.data, ch.message_encoding)   # the SDK's own schema
            sid = w.register_schema(sch.name, sch.encoding, sch.data)
            ids[ch.id] = w.register_channel(topic, ch.message_encoding, sid)
        originals = []
        for sch, ch, msg in reader.iter_messages():
            if ch.topic in (SCENE_TOPIC, TRANSFORMS_TOPIC):
                fxschema.check_message(sch.name, msg.data)                                   # strict parse
                seen[ch.topic] += 1
                originals.append((ch.topic, msg.log_time, msg.data))
                w.add_message(ids[ch.id], log_time=msg.log_time, data=msg.data, publish_time=msg.publish_time)
        w.finish()
    assert seen == {SCENE_TOPIC: N, TRANSFORMS_TOPIC: N}
    with open(copies, "rb") as fh:
        back = [(ch.topic, m.log_time, m.data) for _s, ch, m in make_reader(fh).iter_messages()]
    assert back == originals
    # one scene per slot, at the slot's log time, next to its assignments
    a_times = [t for item in read_json_mcap(path) for (top, t, _) in [item] if top == "assignments"]
    assert [t for top, t, _ in originals if top == SCENE_TOPIC] == a_times


def test_a_damaged_scene_message_is_caught():
    good = fxschema.sdk_schema(fxschema.SCENE_UPDATE)
    with pytest.raises(fxschema.SchemaMismatch):
        fxschema.check_channel(good[0], "jsonschema", good[2], "json")
    with pytest.raises(fxschema.SchemaMismatch):
        fxschema.check_channel(good[0], good[1], good[2][:-1], good[1])
    with pytest.raises(fxschema.SchemaMismatch):
        fxschema.check_message(fxschema.SCENE_UPDATE, b"\x0a\xff\xff\xff")        # truncated field
    with pytest.raises(fxschema.SchemaMismatch):
        fxschema.check_message(fxschema.SCENE_UPDATE, b"\xf8\x07\x01")             # field 127: unknown


def test_entity_ids_are_stable_across_slots(results):
    path, inputs = results
    scenes = [s for s in read_scenes(path)]
    assert len(scenes) == N and not any(isinstance(s, Exception) for s in scenes)
    recs = _records(path, "assignments")
    uav_ids = sorted(u["id"] for u in recs[0]["uavs"])
    for (t_ns, sc), inp, rec in zip(scenes, inputs, recs):
        ids = [e["id"] for e in sc["entities"]]
        assert len(ids) == len(set(ids))
        expect = ({"area", "roads", "bs", "hud"} | {f"uav/{u}" for u in uav_ids} | {f"coverage/{u}" for u in uav_ids}
                  | {f"vehicle/{int(v)}" for v in inp.vehicles.ids})
        assert set(ids) == expect
        assert scene_slot(sc) == inp.slot == rec["slot"]
        # each update first clears the topic's older entities, so vehicles that left vanish
        assert sc["deletions"] == [{"timestamp": sc["entities"][0]["timestamp"], "type": "ALL", "id": ""}]
        assert {e["frame_id"] for e in sc["entities"]} == {"cell"}


def test_scenes_are_deterministic(results, tmp_path):
    path, _ = results
    again = tmp_path / "again.mcap"
    run_replay(TRACE, Config(), FAST, seed=0, slots=N, out=again)

    def scene_bytes(p):
        return [d for item in read_json_mcap(p) for (t, _, d) in [item] if t in (SCENE_TOPIC, TRANSFORMS_TOPIC)]

    assert scene_bytes(again) == scene_bytes(path) and len(scene_bytes(path)) == 2 * N


def test_the_scene_topics_can_be_turned_off(tmp_path):
    run_replay(TRACE, Config(), FAST, slots=2, out=tmp_path / "a.mcap", scene=False)
    run_replay(TRACE, load(None, ["viz.scene=false"]), FAST, slots=2, out=tmp_path / "b.mcap")
    for p in ("a.mcap", "b.mcap"):
        topics = {t for item in read_json_mcap(tmp_path / p) for (t, _, _) in [item]}
        assert topics == {"assignments", "metrics"}
    r = CliRunner().invoke(cli_main, ["replay", TRACE, "--slots", "2", "--trajectory", "hover", "--resources", "static",
                                      "--macro", "none", "--out", str(tmp_path / "c.mcap"), "--no-scene", "-q"])
    assert r.exit_code == 0, r.output
    assert {t for item in read_json_mcap(tmp_path / "c.mcap") for (t, _, _) in [item]} == {"assignments", "metrics"}
    with pytest.raises(ConfigError):
        load(None, ["viz.colour_failed=red"])


# ------------------------------------------------------------------ plot scene
def test_plot_scene_draws_the_file_s_scene_and_rebuilds_one_without_it(results, tmp_path):
    path, _ = results
    runner = CliRunner()
    r = runner.invoke(cli_main, ["plot", "scene", str(path), "--slot", "3", "-o", str(tmp_path / "s.png")])
    assert r.exit_code == 0, r.output
    assert "slot 3" in r.output and "scene topic" in r.output
    png = (tmp_path / "s.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    r = runner.invoke(cli_main, ["plot", "scene", str(path), "--slot", "3", "-o", str(tmp_path / "s2.png")])
    assert (tmp_path / "s2.png").read_bytes() == png                 # same scene, same file
    # without the scene topic: rebuilt from the assignments and the trace, the same picture
    run_replay(TRACE, Config(), FAST, seed=0, slots=5, out=tmp_path / "plain.mcap", scene=False)
    r = runner.invoke(cli_main, ["plot", "scene", str(tmp_path / "plain.mcap"), "--slot", "3", "-o",
                                 str(tmp_path / "rebuilt.png")])
    assert r.exit_code == 0, r.output
    assert "rebuilt" in r.output
    assert (tmp_path / "rebuilt.png").read_bytes() == png
    r = runner.invoke(cli_main, ["plot", "scene", str(path), "--slot", "999", "-o", str(tmp_path / "x.png")])
    assert r.exit_code != 0 and "no slot 999" in r.output


# ------------------------------------------------------------------ record
class _Sink:
    """Collects what a JsonMcapWriter would be given (a test double of the file only)."""

    def __init__(self) -> None:
        self.channels, self.messages = {}, []

    def add_channel(self, topic, name, enc, data, msg_enc):
        self.channels[topic] = (name, enc, data, msg_enc)

    def write_raw(self, topic, payload, t):
        self.messages.append((topic, t, payload))


def test_record_tap_draws_the_recorded_slots_like_the_daemon(results):
    path, inputs = results
    from edgesched.io.messages import tasks_to_msg, uavs_to_msg, vehicles_to_msg

    recs, mets = _records(path, "assignments"), _records(path, "metrics")
    sink = _Sink()
    tap = SceneTap(sink, Config())
    for k, (inp, rec, met) in enumerate(zip(inputs, recs, mets)):
        if k == 2:
            continue                      # slot 2: its vehicles were not recorded
        t = int(round(inp.t * 1e9))
        tap.feed("vehicles", dumps(vehicles_to_msg(inp.slot, inp.t, inp.vehicles)), t)
        tap.feed("tasks", dumps(tasks_to_msg(inp.slot, inp.t, inp.vehicles.ids, inp.tasks)), t)
        tap.feed("uavs", dumps(uavs_to_msg(inp.slot, inp.t, inp.uavs)), t)
    for k, (inp, rec, met) in enumerate(zip(inputs, recs, mets)):
        t = int(round(inp.t * 1e9))
        tap.feed("assignments", dumps(rec), t)
        if k != 4:
            tap.feed("metrics", dumps(met), t)       # slot 4's metrics lost: drawn at the next assignments
    tap.close()
    assert tap.count == N - 1 and tap.skipped == 1
    assert set(sink.channels) == {SCENE_TOPIC, TRANSFORMS_TOPIC}
    scenes = [(t, fxschema.decode(fxschema.SCENE_UPDATE, d)) for top, t, d in sink.messages if top == SCENE_TOPIC]
    assert [scene_slot(s) for _, s in scenes] == [0, 1, 3, 4, 5]
    # the same entities as the scene the daemon would write for the slot
    s0 = build_scene(frame_from_input(inputs[0]), recs[0], mets[0], Config())
    assert next(d for top, _t, d in sink.messages if top == SCENE_TOPIC) == s0.payloads()[SCENE_TOPIC]


# ------------------------------------------------------------------ the layout
def test_the_committed_layout_is_current_and_shows_scene_plots_and_actions():
    from edgesched.viz.layout import LAYOUT_PATH, layout_text

    assert LAYOUT_PATH.read_text() == layout_text(), "run: python -m edgesched.viz.layout"
    text = LAYOUT_PATH.read_text()
    panels = []

    def walk(node):
        if isinstance(node, dict):
            if node.get("type") == "panel":
                panels.append(node)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(json.loads(text))
    kinds = Counter(p["panelType"] for p in panels)
    assert kinds["ThreeDee"] == 1 and kinds["Plot"] >= 2 and kinds["Table"] == 1
    three = next(p for p in panels if p["panelType"] == "ThreeDee")
    assert three["config"]["topics"][SCENE_TOPIC]["visible"] is True
    paths = [s["value"] for p in panels if p["panelType"] == "Plot" for s in p["config"]["paths"]]
    assert "metrics.success_rate" in paths and "metrics.objective" in paths
    assert next(p for p in panels if p["panelType"] == "Table")["config"]["topicPath"] == "assignments.macro.actions"


def test_positions_helper():
    assert positions(np.array([3]), np.array([[1.0, 2.0, 3.0]])) == {3: (1.0, 2.0, 3.0)}
