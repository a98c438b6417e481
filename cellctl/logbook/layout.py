"""The Foxglove layout for the logbook's channels, built with foxglove-sdk's layout types.

Force, position and velocity plots over time (the paper's three panels), the state and contact
as state transitions, the tool in 3D, and the event log. ``config/foxglove/cell.json`` is this
layout as JSON; regenerate it with ``python -m cellctl.logbook.layout > config/foxglove/cell.json``
(a test keeps the two equal). Pure: builds a string.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl


def _plot(title: str, *series: tuple[str, str, bool]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"/cell/samples.{field}", label=label, enabled=on)
                for field, label, on in series
            ],
            show_legend=True,
            legend_display="floating",
            show_x_axis_labels=True,
            show_y_axis_labels=True,
            is_synced=True,
            x_axis_val="timestamp",
        ),
    )


def foxglove_layout() -> str:
    """The layout as indented JSON."""
    plots = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=_plot("Force [N]", ("fn", "F_n", True),
                                       ("fn_filtered", "F_n filt.", True), ("fz", "F_z", False))),
            fl.SplitItem(content=_plot("Position [m]", ("z", "z", True), ("x", "x", False),
                                       ("y", "y", False))),
            fl.SplitItem(content=_plot("Velocity [m/s]", ("vz", "v_z", True),
                                       ("vcmd_z", "v_z commanded", True))),
        ],
    )  # fmt: skip
    side = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                proportion=1,
                content=fl.StateTransitionsPanel(
                    title="State",
                    config=fl.StateTransitionsConfig(
                        paths=[
                            fl.StateTransitionsSeries(
                                value="/cell/state.state_name", label="state"
                            ),
                            fl.StateTransitionsSeries(value="/cell/state.contact", label="contact"),
                        ],
                        is_synced=True,
                    ),
                ),
            ),
            fl.SplitItem(
                proportion=2,
                content=fl.ThreeDeePanel(title="Tool", config=fl.ThreeDeeConfig(follow_tf="world")),
            ),
            fl.SplitItem(
                proportion=2,
                content=fl.LogPanel(
                    title="Events", config=fl.LogConfig(topic_to_render="/cell/events")
                ),
            ),
        ],
    )
    layout = fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=plots),
                fl.SplitItem(proportion=2, content=side),
            ],
        )
    )
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(foxglove_layout(), end="")
