"""The command line of the LCM interface: `alma run --backend lcm`, `alma robot-sim`, `alma replay`.

`alma.cli` registers these; they live here so the LCM options are in one place.
"""

from __future__ import annotations

import gc
import json
import logging
import math
import os
import signal
import sys
from pathlib import Path

from pydrake.geometry import Meshcat

from alma.robot.model import load_robot_model
from alma.station.lcm.replay import read_states, replay
from alma.station.lcm.robot_sim import RobotSim
from alma.viz.replay import write_replay

# Shipped scenarios whose diagram `alma diagram --all` also writes on the lcm backend.
LCM_DIAGRAMS = ("gripper_circle",)


def add_lcm_flags(parser) -> None:
    """--lcm-url, --channel-prefix (override the scenario's `lcm:` block) and --rt-priority."""
    parser.add_argument(
        "--lcm-url",
        metavar="URL",
        help="LCM URL (default: the scenario's, udpm://239.255.76.67:7667?ttl=0)",
    )
    parser.add_argument(
        "--channel-prefix",
        metavar="P",
        help="prefix of the STATE, COMMAND and STATUS channels (default: the scenario's, ALMA_)",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="run under SCHED_FIFO at priority N (1-99), as a robot's control processes do; "
        "needs CAP_SYS_NICE (warns and goes on without it)",
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="simulated time: robot-sim waits for each state's command, the controller clocks on "
        "the state stamps (both sides need it; measures the link apart from the machine's load)",
    )


def set_realtime_priority(priority: int | None) -> bool:
    """SCHED_FIFO at `priority` for this process; False (with a warning) when not allowed."""
    if priority is None:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError, AttributeError) as e:
        print(
            f"alma: --rt-priority {priority} not applied ({e}); running at normal priority",
            file=sys.stderr,
        )
        return False


def add_run_flags(parser) -> None:
    parser.add_argument(
        "--backend",
        choices=["sim", "lcm"],
        help="sim: simulate here; lcm: drive a robot over LCM, e.g. `alma robot-sim` (default: the scenario's)",
    )
    add_lcm_flags(parser)


def apply_lcm_flags(scenario, args) -> None:
    if getattr(args, "backend", None):
        scenario.backend = args.backend
    if args.lcm_url:
        scenario.lcm.url = args.lcm_url
    if args.channel_prefix is not None:
        scenario.lcm.channel_prefix = args.channel_prefix
    if getattr(args, "lockstep", False):
        scenario.lcm.lockstep = True


def setup_run(scenario, args) -> str | None:
    """Applies `alma run`'s LCM flags to the scenario; returns a usage problem, or None."""
    apply_lcm_flags(scenario, args)
    if scenario.backend == "lcm" and (args.meshcat or args.record or args.gamepad):
        return (
            "--meshcat, --record and --gamepad need the sim backend: on lcm, watch the robot with "
            "`alma robot-sim --meshcat`, or record with lcm-logger and play it with `alma replay`"
        )
    if scenario.backend == "lcm":
        set_realtime_priority(args.rt_priority)
        signal.signal(
            signal.SIGTERM, _interrupt
        )  # end the run cleanly: a damping command, then metrics
    return None


def add_commands(sub, scenario_loader) -> None:
    s = sub.add_parser(
        "robot-sim", help="the simulated robot as a separate process that speaks only LCM"
    )
    s.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="shipped scenario name or YAML path (plant, scene, pushes)",
    )
    s.add_argument(
        "--duration",
        type=float,
        default=math.inf,
        help="seconds of physics after the first command, then exit (default: until interrupted)",
    )
    s.add_argument(
        "--wait-timeout",
        type=float,
        default=math.inf,
        metavar="S",
        help="give up if no valid command arrives within S wall-clock seconds",
    )
    s.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="real-time rate (default 1; below 1 on a machine too slow for real time — the controller follows)",
    )
    s.add_argument(
        "--meshcat",
        action="store_true",
        help="show the simulated robot in Meshcat (prints the URL)",
    )
    s.add_argument(
        "--summary",
        metavar="PATH.json",
        help="write the run's summary (modes, rejections, latency)",
    )
    add_lcm_flags(s)
    s.set_defaults(func=lambda args: cmd_robot_sim(args, scenario_loader))

    s = sub.add_parser("replay", help="play the robot states of an LCM log (lcm-logger) in Meshcat")
    s.add_argument("log", metavar="LOG", help="an LCM log file")
    s.add_argument("--channel", help="the state channel (default: the one channel ending in STATE)")
    s.add_argument("--scenario", help="draw this scenario's scene objects too")
    s.add_argument(
        "--record", metavar="PATH.html", help="write a self-contained Meshcat replay and exit"
    )
    s.add_argument("--fps", type=float, default=32.0, help="frames per second drawn (default 32)")
    s.add_argument("--no-wait", action="store_true", help="exit when the log has played")
    s.set_defaults(func=lambda args: cmd_replay(args, scenario_loader))


def cmd_robot_sim(args, scenario_loader) -> int:

    scenario = scenario_loader(args.scenario)
    apply_lcm_flags(scenario, args)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    meshcat = None
    if args.meshcat:
        meshcat = Meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    signal.signal(signal.SIGTERM, _interrupt)
    set_realtime_priority(args.rt_priority)
    robot = RobotSim(scenario, meshcat=meshcat, realtime_rate=args.rate)
    channels = robot.parts.channels
    print(
        f"robot-sim {scenario.name}: state on {channels.state} at {scenario.lcm.state_rate_hz:g} Hz, "
        f"commands on {channels.command}, {scenario.lcm.url}; waiting for the controller",
        flush=True,
    )
    summary = robot.run(args.duration, args.wait_timeout)
    shown = {
        k: v for k, v in summary.items() if not (k.startswith("commands_rejected_") and v == 0)
    }
    print(
        "robot-sim: "
        + ", ".join(
            f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in shown.items()
        ),
        flush=True,
    )
    if args.summary:
        Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
        Path(args.summary).write_text(json.dumps(summary, indent=2) + "\n")
    return 0 if robot.started else 1


def cmd_replay(args, scenario_loader) -> int:

    _, _, model = load_robot_model()
    try:
        log = read_states(Path(args.log), model, args.channel)
    except (OSError, ValueError) as e:
        print(f"alma replay: {e}", file=sys.stderr)
        return 2
    scenario = scenario_loader(args.scenario)  # (None: the schema's defaults, no scene objects)
    meshcat = Meshcat()
    if not args.record:
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    skipped = f", skipped {log.skipped}" if log.skipped else ""
    print(
        f"replay: {len(log.times)} states on {log.channel} over {log.times[-1]:.2f} s{skipped}",
        flush=True,
    )
    frames = replay(log, meshcat, scenario, fps=args.fps, realtime=not args.record)
    if args.record:
        print(f"  replay       {write_replay(meshcat, Path(args.record))} ({frames} frames)")
    elif not args.no_wait and sys.stdin.isatty():
        input("Press Enter to quit (Meshcat stays up until then) ")
    del meshcat
    gc.collect()  # Meshcat must be destroyed on this (its) thread, not by a later GC elsewhere
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt
