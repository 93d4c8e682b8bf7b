"""The Foxglove layout of docs/foxglove_layout.json, built with the foxglove-sdk's layout
types: ``python -m logs.layout [VEHICLE] > docs/foxglove_layout.json``.

Map (raw GPS, the filter's estimate and the mission), 3D (the frames of truth and of the
estimate in ``ned``, seen from ``enu``), plots of attitude and altitude (truth against
the estimate) and of the motor pulses, and the log. It works on a flight file and on
``quad-logs live`` alike: both have these channels.
"""

from __future__ import annotations

import json
import sys

import foxglove.layouts as fl

SERIES_COLOURS = {"truth": "#000000", "estimate": "#1f77b4"}


def _series(path: str, label: str, colour: str | None = None) -> fl.PlotSeries:
    return fl.PlotSeries(value=path, label=label, color=colour, enabled=True)


def layout(vehicle_id: str = "1") -> fl.Layout:
    key = f"quad/{vehicle_id}"
    map_panel = fl.MapPanel(
        config=fl.MapConfig(
            follow_topic="foxglove/estimate_fix",
            topic_colors={
                "foxglove/gps": "#ff7f0e",
                "foxglove/estimate_fix": "#1f77b4",
                "foxglove/mission": "#2ca02c",
            },
            zoom_level=18,
        )
    )
    three_d = fl.ThreeDeePanel(
        config=fl.ThreeDeeConfig(fixed_frame="enu", follow_tf="base_link_estimate")
    )
    attitude = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[
                _series(f"{key}/truth.euler_deg[0]", "roll truth", SERIES_COLOURS["truth"]),
                _series(f"{key}/estimate/attitude.euler_deg[0]", "roll estimate"),
                _series(f"{key}/truth.euler_deg[1]", "pitch truth", "#7f7f7f"),
                _series(f"{key}/estimate/attitude.euler_deg[1]", "pitch estimate", "#d62728"),
            ],
            show_legend=True,
        )
    )
    altitude = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[
                _series(f"{key}/truth.alt_msl_m", "altitude truth", SERIES_COLOURS["truth"]),
                _series(f"{key}/estimate/position.alt_msl_m", "altitude estimate"),
                _series(f"{key}/sensors/gps.alt_msl_m", "altitude GPS", "#ff7f0e"),
            ],
            show_legend=True,
        )
    )
    motors = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[_series(f"{key}/actuators.pulse_ms[{k}]", f"motor {k + 1}") for k in range(4)],
            show_legend=True,
        )
    )
    log = fl.LogPanel(config=fl.LogConfig(topic_to_render="foxglove/log"))

    def split(direction: str, *items: tuple[float, object]) -> fl.SplitContainer:
        return fl.SplitContainer(
            direction=direction,
            items=[fl.SplitItem(proportion=p, content=c) for p, c in items],
        )

    plots = split("column", (1, attitude), (1, altitude), (1, motors))
    left = split("column", (2, map_panel), (1, log))
    return fl.Layout(content=split("row", (1, left), (1, three_d), (1, plots)))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    print(json.dumps(json.loads(layout(*args[:1]).to_json()), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
