"""A trial as a scenario: the shipped scenario with the trial's perturbations applied."""

from __future__ import annotations

import math
from dataclasses import replace

from alma.campaign.trials import Trial
from alma.control.wbc_config import Wbc
from alma.estimation.estimation_config import Filter
from alma.scenario import SceneObject, load_scenario
from alma.station.sim.disturbances import Push
from alma.station.sim.sensing import Sensing

PAYLOAD_NAME = "campaign_payload"


def trial_scenario(trial: Trial, duration: float | None = None):
    """The scenario of a trial (outputs off: a campaign writes metrics, not replays).

    The payload is unmodelled mass at the gripper: the mass of the object a scenario carries
    (a grasped free object, as `payload_human`'s box), else the mass of a 12 cm cube (no collision geometry:
    it does not block a handle) welded 7 cm ahead of the gripper frame."""
    s = load_scenario(trial.scenario)
    s.name = f"{s.name}-trial{trial.index}"
    if duration is not None:
        s.duration = float(duration)
    s.ground_friction = float(trial.friction)
    carried = [o for o in s.scene_objects if o.grasp and o.attach == "free"]
    if (
        carried and trial.payload_kg > 0
    ):  # the scenario carries an object: the trial's payload is its mass
        carried[0].mass_kg = float(trial.payload_kg)
    elif trial.payload_kg > 0:  # else a payload welded to the gripper
        s.scene_objects.append(
            SceneObject(
                name=PAYLOAD_NAME,
                file="payload_mass.sdf",
                relative_to="gripper",
                xyz=[0.07, 0.0, 0.0],
                attach="gripper",
                mass_kg=float(trial.payload_kg),
            )
        )
    if trial.push_impulse_ns > 0 and trial.push_time_s < s.duration:
        a = math.radians(trial.push_direction_deg)
        f = trial.push_force_n
        s.pushes.append(
            Push(
                t=float(trial.push_time_s),
                duration=float(trial.push_duration_s),
                force=[f * math.cos(a), f * math.sin(a), 0.0],
            )
        )
    s.sensing = Sensing(
        base_angle_noise=trial.base_angle_noise,
        base_position_noise=trial.base_position_noise,
        velocity_noise=trial.velocity_noise,
        joint_position_noise=trial.joint_noise,
        torque_noise=trial.torque_noise,
        latency_ticks=int(trial.latency_ticks),
        seed=int(trial.mass_seed),
    )
    if isinstance(s.estimation, Filter):  # the IMU the state estimator reads
        s.estimation = replace(
            s.estimation,
            imu_noise_scale=float(trial.imu_noise_scale),
            imu_bias_scale=float(trial.imu_bias_scale),
            seed=int(trial.imu_seed),
        )
    if isinstance(s.controller, Wbc):
        s.controller.model_mass_error = float(trial.mass_error)
        s.controller.model_mass_seed = int(trial.mass_seed)
    s.outputs.record = s.outputs.diagram = False
    return s
