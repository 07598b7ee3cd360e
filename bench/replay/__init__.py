"""Vibration replay: a recorded torque into the quarter car, with and without ripple (§6).

``bench replay RUN.mcap`` is :func:`replay_recording`; the physics and metrics are
``sim.vibration``'s. Files: ``replay.mcap`` (:mod:`bench.replay.mcap_out`), ``replay.json``,
and the Figs. 9-16 PNGs (:mod:`bench.replay.figures`).
"""

from bench.replay.figures import SIGNALS, figure_file_name, plot_vibration_figures
from bench.replay.mcap_out import (
    DISPLAY_GAIN,
    INPUT_TOPIC,
    SCENARIO_TOPICS,
    TF_TOPIC,
    field_name,
    write_replay_mcap,
)
from bench.replay.replay import (
    JSON_NAME,
    MAX_STEP_S,
    MCAP_NAME,
    ReplayOptions,
    ReplayResult,
    replay_grid,
    replay_recording,
    replay_trace,
)
from bench.replay.torque import (
    MEASURED,
    TORQUE_FIELDS,
    TORQUE_SOURCES,
    TRUTH,
    TorqueSource,
    TorqueTrace,
    recorded_torque,
    vehicle_for_replay,
)

__all__ = [
    "DISPLAY_GAIN",
    "INPUT_TOPIC",
    "JSON_NAME",
    "MAX_STEP_S",
    "MCAP_NAME",
    "MEASURED",
    "SCENARIO_TOPICS",
    "SIGNALS",
    "TF_TOPIC",
    "TORQUE_FIELDS",
    "TORQUE_SOURCES",
    "TRUTH",
    "ReplayOptions",
    "ReplayResult",
    "TorqueSource",
    "TorqueTrace",
    "field_name",
    "figure_file_name",
    "plot_vibration_figures",
    "recorded_torque",
    "replay_grid",
    "replay_recording",
    "replay_trace",
    "vehicle_for_replay",
    "write_replay_mcap",
]
