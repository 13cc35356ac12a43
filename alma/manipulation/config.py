"""Scenario blocks of the manipulation systems, loadable with `yaml_load_typed` like the rest of
`alma/scenario.py`: pure data (the systems are built in
`alma/manipulation/wiring.py`), e.g.

    gripper:
      frame: B                       # the twist command's frame: I (inertial) or B (base)
      waypoints_relative: true       # waypoints are offsets from the pose at the first one
      waypoints:
        - {t: 1.0, xyz: [0, 0, 0]}
        - {t: 3.0, xyz: [0.2, 0, -0.3], rpy_deg: [0, 30, 0]}
    contact_estimation: {gain: 50.0}
    force_walking: {threshold: 12.0, gain: 0.02, max_speed: 0.3}
    door_opening: {door: door, handle_frame: handle, open_speed: 0.2, target_angle_deg: 85}
    box_delivery: {box: box, grasp_frame: grasp, place_position: [2.1, 0.9, 0.5]}
"""

# No `from __future__ import annotations`: yaml_load_typed reads these field types at runtime.

import math
from dataclasses import dataclass, field

from alma.manipulation.gripper_trajectory import GripperWaypoint


@dataclass
class GripperReferenceConfig:
    """`GripperReference` settings: the reference frame and an optional planned trajectory."""

    frame: str = "I"  # "I" | "B": the frame of the reference when no trajectory runs
    waypoints: list[GripperWaypoint] = field(default_factory=list)
    waypoints_frame: str = "I"  # "I" | "B"
    waypoints_relative: bool = True


@dataclass
class ContactEstimationConfig:
    """`ContactForceEstimator` settings. `rate_hz` 0 = the plant's step (1/time_step): sampling a
    discrete plant at its own step is lossless, other rates see 2 or 3 steps per period."""

    rate_hz: float = 0.0
    gain: float = 50.0  # K_O, 1/s: the observer's bandwidth (time constant 1/K_O)
    contacts: list[bool] = field(
        default_factory=lambda: [True] * 5
    )  # without a contact_state input
    always_gripper: bool = True  # estimate the gripper wrench whatever its contact flag
    # Take the contact set from the WBC's contact state (the gait's schedule). Off (default): all
    # five limbs are always unknowns — the least squares is over-determined (18 unknowns, 24
    # equations), a foot in the air simply estimates ≈ 0, and a foot that lands early or late
    # (an impact the schedule does not know of) is not mistaken for a force on the gripper.
    use_contact_state: bool = False


@dataclass
class ForceWalkingConfig:
    """`ForceTriggeredWalking` settings (Fig. 6): the estimated horizontal force on the gripper
    drives the base velocity command (`force_walking.py` has the law)."""

    rate_hz: float = 100.0
    threshold: float = 12.0  # N: a horizontal force above this starts walking
    deadband: float = 8.0  # N (≤ threshold): while walking, the force below this commands no speed
    gain: float = 0.02  # (m/s)/N above the deadband
    max_speed: float = 0.3  # m/s, saturation of the commanded speed
    max_acceleration: float = 0.5  # m/s², smoothing of the command (rate limit)
    force_time_constant: float = 0.1  # s, low-pass of the force estimate
    timeout: float = 1.0  # s below the threshold (speed 0) before going back to stand
    yaw_gain: float = 0.0  # (rad/s)/rad: turn towards the force (0 = translate only)
    max_yaw_rate: float = 0.4  # rad/s
    walk_gait: str = "trot"
    stand_gait: str = "stand"
    force_offset: list[float] = field(default_factory=lambda: [0.0, 0.0])  # N, W: subtracted (bias)
    enable_after: float = (
        1.0  # s: the force is ignored before (landing, the payload settling in the grip)
    )


@dataclass
class BoxDeliveryConfig:
    """`BoxDelivery` settings (Sec. V-B, Fig. 6): pick the box up, carry it with the human
    (force-triggered walking), put it down at `place_position` (`box_delivery.py` has the phases).
    The controller is told the grasp frame's pose as the box rests and where that frame goes;
    not the box's mass."""

    box: str = "box"  # the scene object
    grasp_frame: str = "grasp"  # its frame the gripper frame G closes on
    place_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, W: G's
    rate_hz: float = 400.0
    approach_start: float = 0.5  # s
    approach_speed: float = 0.15  # m/s (and 0.5 rad/s) at most
    approach_gain: float = 3.0  # 1/s on the pose error
    approach_timeout: float = 8.0  # s: no grasp by then → GAVE_UP (0: never)
    grasp_tolerance: float = 0.005  # m: the measured gripper at the grasp frame ...
    grasp_angle_tolerance: float = 0.03  # rad ...
    grasp_dwell: float = 0.8  # s there: the gripper has closed (capture, then weld)
    measurement_time_constant: float = 0.05  # s
    servo_time_constant: float = 0.3  # s (0: the reference goes to the grasp frame itself)
    servo_max_offset_m: float = 0.05
    servo_max_offset_rad: float = 0.3
    lift_height: float = 0.25  # m
    lift_duration: float = 2.0  # s
    lift_settle: float = 0.5  # s after the lift before walking is enabled
    place_delay: float = 0.5  # s stood after walking (or near p_T) before placing
    place_radius: float = 0.15  # m: the gripper this near p_T's x-y ends the carry
    place_speed: float = 0.1  # m/s of the reference while placing and retreating
    place_xy_tolerance: float = 0.02  # m: across done, lower
    place_settle: float = 0.5  # s at the place position before opening
    release_dwell: float = 0.5  # s open before backing off
    retreat_distance: float = 0.12  # m along −x_G
    retreat_height: float = 0.08  # m


@dataclass
class DoorOpeningConfig:
    """`DoorOpening` settings (Sec. V-C, Fig. 7): reach the handle, then push it open with a
    commanded contact force while trotting through. The controller is told only the handle's
    pose (`door`'s frame `handle_frame` as placed in the scene); not the door's width, hinge,
    stiffness or damping (`door.py` has the law)."""

    door: str = "door"  # the scene object
    handle_frame: str = "handle"  # its grasp frame (x: push direction, z: up)
    # Or the handle's pose given outright, [x, y, z (m), roll, pitch, yaw (deg)] in W (a real robot).
    handle_pose: list[float] = field(default_factory=list)
    rate_hz: float = 400.0
    approach_start: float = 0.5  # s: the gripper starts towards the handle
    approach_speed: float = 0.15  # m/s (and 0.5 rad/s) at most
    approach_gain: float = 2.0  # 1/s on the pose error
    grasp_tolerance: float = 0.01  # m: the measured gripper at the handle ...
    grasp_angle_tolerance: float = 0.05  # rad: ... and aligned with it ...
    grasp_dwell: float = 0.3  # s ... for this long: the gripper has closed, force control starts
    measurement_time_constant: float = (
        0.05  # s: low-pass of the measured gripper pose for that check
    )
    # Servo the measured gripper onto the handle (the reference's target absorbs the WBC's steady
    # tracking offset); 0: the reference goes to the handle itself.
    servo_time_constant: float = 0.3  # s
    servo_max_offset_m: float = 0.05
    servo_max_offset_rad: float = 0.3
    approach_timeout: float = (
        8.0  # s from the approach's start to the push, else give up (0: never)
    )
    # The unlock phase (`door_unlock.py`), after the grasp: a planned wrench pushes the handle
    # down and towards the door until the measured gripper shows the unlock, else DOOR_STUCK.
    unlock_force_lateral: float = 8.0  # N along the push direction ...
    unlock_force_down: float = 25.0  # N ... and down, ...
    unlock_ramp: float = 2.0  # s ... reached over this ramp, then held
    unlock_turn_deg: float = 30.0  # unlocked: the handle turned this far, ...
    unlock_travel_m: float = 0.01  # ... or the gripper moved this far along the push direction
    unlock_timeout: float = 5.0  # s without the unlock: DOOR_STUCK
    unlock_release: float = 0.5  # s: the downward force released after the unlock
    open_speed: float = 0.2  # m/s: desired handle speed along the push direction
    speed_ramp: float = 1.0  # s to ramp the desired speed up
    target_angle_deg: float = 85.0  # desired speed 0 beyond (hold the door there)
    force_feedforward: float = 5.0  # N
    force_kp: float = 60.0  # N/(m/s) on the speed error
    force_ki: float = 60.0  # N/m on its integral
    force_min: float = 0.0  # N (never pull)
    force_max: float = 40.0  # N
    force_rate_limit: float = 100.0  # N/s
    walk_start_angle_deg: float = 25.0  # start trotting forward beyond this estimated angle
    walk_speed: float = 0.2  # m/s forward (base-yaw frame)
    walk_lateral_speed: float = 0.0  # m/s
    walk_distance: float = 1.3  # m: stop walking after this much forward travel
    # Keep to the walking line (the base's heading and position at the walk's start): the door
    # pushes the robot sideways, so lateral velocity and yaw rate feed back the drift from it.
    walk_line_gain: float = 1.0  # (m/s)/m
    walk_line_ki: float = (
        1.0  # (m/s)/(m·s): the integral removes the steady drift of a constant push
    )
    walk_heading_gain: float = 1.0  # (rad/s)/rad
    walk_max_correction: float = 0.25  # m/s and rad/s
    walk_gait: str = "trot"
    stand_gait: str = "stand"


def manipulation_problems(s) -> list[tuple[str, str]]:
    """(field, problem) for the manipulation blocks of a `Scenario` and its grasping scene objects."""
    out: list[tuple[str, str]] = []
    names = [o.name for o in s.scene_objects]
    if s.gripper is not None:
        for name in ("frame", "waypoints_frame"):
            if getattr(s.gripper, name) not in ("I", "B"):
                out.append((f"gripper.{name}", f"must be I or B, got {getattr(s.gripper, name)!r}"))
    if s.contact_estimation is not None and len(s.contact_estimation.contacts) != 5:
        out.append(("contact_estimation.contacts", "needs 5 flags (LF, RF, LH, RH, gripper)"))
    if s.force_walking is not None:
        if s.locomotion is None:
            out.append(("force_walking", "needs the locomotion planner (`locomotion:`)"))
        if s.contact_estimation is None:
            out.append(
                (
                    "force_walking",
                    "walks on the estimated gripper force: needs `contact_estimation:`",
                )
            )
        if not 0 <= s.force_walking.deadband <= s.force_walking.threshold:
            out.append(("force_walking.deadband", "must be in [0, threshold]"))
    if s.door_opening is not None:
        if s.gripper is None or s.locomotion is None:
            out.append(("door_opening", "needs `gripper:` and `locomotion:`"))
        elif s.force_walking is not None:
            out.append(
                ("door_opening", "cannot be combined with force_walking (both drive the base)")
            )
        if not s.door_opening.handle_pose and s.door_opening.door not in names:
            out.append(("door_opening.door", f"no scene object named {s.door_opening.door!r}"))
    if s.box_delivery is not None:
        if s.gripper is None or s.force_walking is None:
            out.append(("box_delivery", "needs `gripper:` and `force_walking:`"))
        elif s.door_opening is not None:
            out.append(("box_delivery", "cannot be combined with door_opening"))
        if s.box_delivery.box not in names:
            out.append(("box_delivery.box", f"no scene object named {s.box_delivery.box!r}"))
        if len(s.box_delivery.place_position) != 3:
            out.append(("box_delivery.place_position", "needs [x, y, z]"))
    if s.human is not None:
        if s.human.object not in names:
            out.append(("human.object", f"no scene object named {s.human.object!r}"))
        out += [(f"human.{k}", why) for k, why in s.human.problems()]
    r = s.references
    if s.gripper is not None and (
        r.gripper_waypoints or r.gripper_position or r.gripper_rpy or r.gripper_phases
    ):
        out.append(
            (
                "gripper",
                "cannot be combined with scripted gripper references (both drive the gripper)",
            )
        )
    for i, o in enumerate(s.scene_objects):
        if o.grasp_engage_distance < 0 or o.grip_force_limit < 0 or o.mass_kg < 0:
            out.append(
                (
                    f"scene_objects[{i}]",
                    "grasp_engage_distance, grip_force_limit and mass_kg must be >= 0",
                )
            )
        if not 0 < o.grasp_engage_angle <= math.pi:
            out.append(
                (
                    f"scene_objects[{i}].grasp_engage_angle",
                    f"must be in (0, pi], got {o.grasp_engage_angle}",
                )
            )
        if (o.grasp_frame or o.grasp_engage_distance > 0 or o.grip_force_limit > 0) and not o.grasp:
            out.append(
                (
                    f"scene_objects[{i}].grasp",
                    "grasp_frame / grasp_engage_distance / grip_force_limit need grasp: true",
                )
            )
        if o.grip_force_limit > 0 and o.attach != "free":
            out.append(
                (
                    f"scene_objects[{i}].grip_force_limit",
                    "only a free object can slip out of the grip",
                )
            )
        if o.door is not None:
            out += [(f"scene_objects[{i}].door.{k}", why) for k, why in o.door.problems()]
    return out
