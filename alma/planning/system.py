"""`LocomotionPlanner`: the LeafSystem adapter of `locomotion.LocomotionCore`.

A periodic update at `rate_hz` reads the estimated state (and, when connected, the base
velocity command [vx, vy, yaw rate] in the base-yaw frame; else the scenario's command
schedule), steps the core and stores the WBC references, output as state (zero-order hold):
`contact_state`, `com_ref`, `torso_ref`, `swing_feet_ref`, `gripper_ref` — the layouts of
`alma/control/references.py`. References are computed for the next tick's time, so the WBC,
which reads them one tick later, tracks them without lag.

The optional `measured_joint_torques` input (n_τ, actuator order; the station's) feeds a
momentum observer of the foot contact forces (`estimation.limb_observer.LimbForceObserver`), the force evidence
of the early touchdown detection; unconnected, only the foot kinematics are used. The planner
never reads the simulator's contact results.

The planner's runtime (schedule, plans, swing splines) lives in the system, not in the
Context: one Simulator per planner instance; it restarts at every initialization.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from alma.control.references import PORT_SIZES
from alma.control.terms import DynamicsTerms
from alma.estimation.limb_observer import LimbForceObserver
from alma.planning.config import Locomotion
from alma.planning.locomotion import Command, LocomotionCore
from alma.robot.model import load_robot_model

COMMAND_LIMIT = 1.5

OUTPUTS = ("contact_state", "com_ref", "torso_ref", "swing_feet_ref", "gripper_ref")


class LocomotionPlanner(LeafSystem):
    def __init__(self, config: Locomotion, mass_scales: dict | None = None):
        """`mass_scales`: per-body mass factors of the controller side's model (`DynamicsTerms`:
        the COM the planner plans from and the touchdown observer's M, h)."""
        super().__init__()
        self.set_name("locomotion_planner")
        plant, _, model = load_robot_model()
        self.model = model
        self.config = config
        self._terms = DynamicsTerms(plant, model, mass_scales)
        self._period = 1.0 / config.rate_hz
        self.core = LocomotionCore(config, model.legs)
        # Commands beyond this (m/s, rad/s) are clipped; non-finite ones stop the robot. Both
        # kinds of bad input are counted in `rejected_commands`.
        self._command_limit = COMMAND_LIMIT
        self.rejected_commands = 0
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._command_port = self.DeclareVectorInputPort("base_velocity_command", 3)
        # Optional: an index into `gait_names` (a gamepad's toggle); negative = no request.
        self._gait_port = self.DeclareVectorInputPort("gait_command", 1)
        self._torque_port = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        self._tau_rows = np.array(
            [model.v_start[j] for j in model.joint_names]
        )  # τ -> u layout (Sᵀτ)
        self._observer = LimbForceObserver(
            {leg: [model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs},
            config.early_touchdown.observer_gain,
        )
        self.gait_names = tuple(self.core.gaits)
        self._refs = {name: self.DeclareDiscreteState(PORT_SIZES[name]) for name in OUTPUTS}
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        for name in OUTPUTS:
            self.DeclareStateOutputPort(name, self._refs[name])

    def _initialize(self, context, state):
        self.core = LocomotionCore(self.config, self.model.legs)
        self._observer.reset()
        self._step(context, state, context.get_time())

    def _update(self, context, state):
        self._step(context, state, context.get_time() + self._period)

    def _step(self, context, state, t_ref: float):
        x = self._state_port.Eval(context)
        m = self.model
        if not np.all(np.isfinite(x)):
            return  # hold the last references; the WBC reports the bad state itself
        terms = self._terms.update(x[: m.nq], x[m.nq :])
        command = self.core.command_at(t_ref)
        if self._command_port.HasValue(context):
            v = self._command_port.Eval(context)
            if np.all(np.isfinite(v)):
                vx, vy, wz = np.clip(v, -self._command_limit, self._command_limit)
                command = Command(float(vx), float(vy), float(wz), command.gait)
            else:  # a bad command (a wire, a gamepad): stop, and count it
                self.rejected_commands += 1
                command = Command(0.0, 0.0, 0.0, command.gait)
        if self._gait_port.HasValue(context):
            g = float(self._gait_port.Eval(context)[0])
            k = int(round(g)) if math.isfinite(g) else -1
            if 0 <= k < len(self.gait_names):
                command.gait = self.gait_names[k]
            elif not (math.isfinite(g) and g < 0):  # (negative: no request)
                self.rejected_commands += 1
        refs = self.core.step(
            t_ref, terms, command, self._foot_forces(context, terms)
        ).port_vectors()
        for name in OUTPUTS:
            state.get_mutable_discrete_state(self._refs[name]).set_value(refs[name])

    def _foot_forces(self, context, terms) -> dict | None:
        """Estimated foot forces from the measured joint torques (None: port not connected, a
        non-finite sample, or the observer's first tick)."""
        if not self._torque_port.HasValue(context):
            return None
        tau = self._torque_port.Eval(context)
        if not np.all(np.isfinite(tau)):
            self._observer.reset()
            return None
        tau_u = np.zeros(self.model.nv)
        tau_u[self._tau_rows] = tau[[self.model.actuator_index[j] for j in self.model.joint_names]]
        started = self._observer.running
        self._observer.update(context.get_time(), terms.M, terms.h, terms.u, tau_u)
        if not started:
            return None
        return {
            leg: self._observer.force(leg, terms.J_feet_all[3 * i : 3 * i + 3])
            for i, leg in enumerate(self.model.legs)
        }
