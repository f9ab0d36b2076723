"""The Foxglove layout for edgesched (``docs/foxglove/edgesched-layout.json``), built with the
SDK's layout types (``foxglove.layouts``).  It works for a results file and for the live view
alike, since both carry the same topics.

* a 3-D panel on ``scene`` (frames from ``transforms``; camera over the cell, following
  ``world``);
* plots per slot: ``metrics.success_rate``, ``metrics.objective`` with
  ``metrics.objective_without_macro``, and the stage latencies ``metrics.latency_ms.*``;
* a table of the slot's macro actions, ``assignments.macro.actions``.

``python -m edgesched.viz.layout [OUT]`` writes it (the test checks that the committed file is
current).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from edgesched.viz.scene import SCENE_TOPIC, TRANSFORMS_TOPIC, WORLD_FRAME

LAYOUT_PATH = Path("docs/foxglove/edgesched-layout.json")


def build_layout() -> dict:
    import foxglove.layouts as fl

    three_d = fl.ThreeDeePanel(
        title="cell: UAVs, coverage, vehicles by outcome, links",
        config=fl.ThreeDeeConfig(
            follow_tf=WORLD_FRAME,
            follow_mode="follow-none",
            camera_state=fl.ThreeDeeCameraState(distance=420.0, perspective=True, phi=55.0, theta_offset=35.0,
                                                target_offset=(0.0, 0.0, 0.0), fovy=45.0, near=0.5, far=5000.0),
            scene=fl.BaseRendererSceneSettings(background_color="#ffffff", label_scale_factor=1.0),
            topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True, show_outlines=True,
                                                                        selected_id_variable="selected_entity")},
            layers={"grid": fl.BaseRendererGridLayerSettings(visible=False, instance_id="grid", label="Grid")},
        ),
    )
    success = fl.PlotPanel(title="success rate per slot", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value="metrics.success_rate", label="success rate", enabled=True)],
        min_y_value=0.0, max_y_value=1.0, show_legend=True))
    objective = fl.PlotPanel(title="objective per slot", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value="metrics.objective", label="objective", enabled=True),
               fl.PlotSeries(value="metrics.objective_without_macro", label="objective without macro",
                             enabled=True, line_style="dashed")],
        show_legend=True))
    latency = fl.PlotPanel(title="stage latencies per slot (ms)", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"metrics.latency_ms.{k}", label=k, enabled=True)
               for k in ("slot", "trajectory", "resources", "macro", "lp")],
        show_legend=True))
    actions = fl.TablePanel(title="macro actions of the slot", config=fl.TableConfig(topic_path="assignments.macro.actions"))
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=1, content=success),
            fl.SplitItem(proportion=1, content=objective),
            fl.SplitItem(proportion=1, content=latency),
            fl.SplitItem(proportion=1, content=actions),
        ])),
    ]))
    return json.loads(layout.to_json())


def layout_text() -> str:
    return json.dumps(build_layout(), indent=2, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else LAYOUT_PATH
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(layout_text())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()


__all__ = ["LAYOUT_PATH", "build_layout", "layout_text", "TRANSFORMS_TOPIC"]
