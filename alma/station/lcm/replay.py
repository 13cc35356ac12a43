"""`alma replay LOG`: plays the robot states of an LCM log (e.g. from `lcm-logger`) in Meshcat.

The log is read with LCM's own `EventLog`. Events on the state channel (by default every
channel ending in `STATE` whose messages decode as `robot_state_t`) are validated like the
controller does (`lcm_codec.decode_state`); malformed ones are skipped and counted. The
robot is drawn on a default scene (robot and ground) — or the scenario's, when given —
through the sim station's Meshcat visualizer, and the animation is recorded: it plays
live at the log's pace and can be written as a self-contained HTML replay.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import lcm
import numpy as np

from alma.station.lcm.codec import Rejection, decode_state
from alma.station.lcm.lcmtypes import robot_state_t
from alma.station.sim.station import make_sim_station
from alma.viz.replay import frame_robot

if TYPE_CHECKING:  # the type alone: the station never imports the schema (issue 13)
    from alma.scenario import Scenario


@dataclass
class LogStates:
    channel: str
    times: np.ndarray  # s since the first state, from the messages' utime
    states: np.ndarray  # (T, nq + nv)
    skipped: dict[str, int] = field(default_factory=dict)  # rejection kind -> count
    channels: dict[str, int] = field(default_factory=dict)  # every channel in the log -> events


def read_states(path: Path, model, channel: str | None = None) -> LogStates:
    """The valid robot states of an LCM log file, in log order."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such log file")
    counts: dict[str, int] = {}
    by_channel: dict[str, list] = {}
    skipped: dict[str, int] = {}
    for event in lcm.EventLog(str(path), "r"):
        counts[event.channel] = counts.get(event.channel, 0) + 1
        if channel is not None and event.channel != channel:
            continue
        if channel is None and not event.channel.endswith("STATE"):
            continue
        try:
            msg = robot_state_t.decode(event.data)
        except Exception:  # noqa: BLE001 - another type, or truncated bytes
            skipped["undecodable"] = skipped.get("undecodable", 0) + 1
            continue
        decoded = decode_state(msg, model)
        if isinstance(decoded, Rejection):
            skipped[decoded.kind] = skipped.get(decoded.kind, 0) + 1
            continue
        by_channel.setdefault(event.channel, []).append(decoded)
    if not by_channel:
        wanted = repr(channel) if channel else "a *STATE channel"
        raise ValueError(
            f"{path}: no valid robot_state_t messages on {wanted} (channels: {counts or 'none'})"
        )
    if len(by_channel) > 1:
        raise ValueError(
            f"{path}: robot states on several channels {sorted(by_channel)}: pick one with --channel"
        )
    name, states = next(iter(by_channel.items()))
    utime0 = states[0].utime
    return LogStates(
        channel=name,
        times=np.array([(s.utime - utime0) * 1e-6 for s in states]),
        states=np.array([s.x for s in states]),
        skipped=skipped,
        channels=counts,
    )


def replay(
    log: LogStates, meshcat, scenario: Scenario, fps: float = 32.0, realtime: bool = True
) -> int:
    """Draws the states in `meshcat` at `fps` in `scenario`'s scene (`alma replay` without
    --scenario: the schema's defaults, no scene objects), recording the animation; returns
    frames drawn."""
    station = make_sim_station(scenario, meshcat=meshcat, record_fps=fps)
    frame_robot(meshcat, scenario.outputs.camera_target, scenario.outputs.camera_position)
    context = station.diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    visualizer_context = station.visualizer.GetMyContextFromRoot(context)
    model = station.model
    station.visualizer.StartRecording(set_transforms_while_recording=True)
    frames, next_t = 0, 0.0
    start = time.perf_counter()
    for t, x in zip(log.times, log.states):
        if t + 1e-9 < next_t:
            continue
        if realtime:
            delay = start + t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        context.SetTime(float(t))
        station.plant.SetPositions(plant_context, station.robot, x[: model.nq])
        station.visualizer.ForcedPublish(visualizer_context)
        frames += 1
        next_t = t + 1.0 / fps
    station.visualizer.StopRecording()
    station.visualizer.PublishRecording()
    return frames
