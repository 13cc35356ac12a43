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

The planner's runtime (`LocomotionCore`: schedule, plans, swing splines) and its count of
rejected commands live in the Context (abstract state), so two Contexts of one diagram run
independently. They are read through output ports: `runtime` (the core, for overlays) and
`diagnostics` (`PlannerDiagnostics.summary()`, for the run's metrics) and `rejected_commands`.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from alma.control.references import PORT_SIZES
from alma.control.terms import DynamicsTerms
from alma.estimation.limb_observer import (
    LimbForceObserver,
    observer_force,
    observer_state_fields,
    observer_update,
)
from alma.planning.config import Locomotion
from alma.planning.locomotion import Command, LocomotionCore
from alma.robot.model import load_robot_model

COMMAND_LIMIT = 1.5

OUTPUTS = ("contact_state", "com_ref", "torso_ref", "swing_feet_ref", "gripper_ref")


class LocomotionPlanner(LeafSystem):
    def __init__(self, config: Locomotion, mass_scales: dict | None = None, robot=None):
        """`mass_scales`: per-body mass factors of the controller side's model (`DynamicsTerms`:
        the COM the planner plans from and the touchdown observer's M, h). `robot`: the
        diagram's (plant, instance, RobotModel) (default `load_robot_model()`)."""
        super().__init__()
        self.set_name("locomotion_planner")
        plant, _, model = robot or load_robot_model()
        self.model = model
        self.config = config
        self._terms = DynamicsTerms(plant, model, mass_scales)
        self._period = 1.0 / config.rate_hz
        core = LocomotionCore(config, model.legs)  # (validates the config; a template)
        # Commands beyond this (m/s, rad/s) are clipped; non-finite ones stop the robot. Both
        # kinds of bad input are counted in `rejected_commands` (diagnostics).
        self._command_limit = COMMAND_LIMIT
        self._core = self.DeclareAbstractState(AbstractValue.Make(core))
        self._rejected = self.DeclareAbstractState(AbstractValue.Make(0))
        self._state_port = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._command_port = self.DeclareVectorInputPort("base_velocity_command", 3)
        # Optional: an index into `gait_names` (a gamepad's toggle); negative = no request.
        self._gait_port = self.DeclareVectorInputPort("gait_command", 1)
        self._torque_port = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        self._tau_rows = np.array(
            [model.v_start[j] for j in model.joint_names]
        )  # τ -> u layout (Sᵀτ)
        # The touchdown observer's rows, gain and groups (its state lives in the Context: `_obs`)
        self._observer = LimbForceObserver(
            {leg: [model.v_start[j] for j in model.leg_joints[leg]] for leg in model.legs},
            config.early_touchdown.observer_gain,
        )
        n_obs = sum(n for _, n in observer_state_fields(len(self._observer.rows), model.nv))
        self._obs = self.DeclareDiscreteState(n_obs)
        self.gait_names = tuple(core.gaits)
        self._refs = {name: self.DeclareDiscreteState(PORT_SIZES[name]) for name in OUTPUTS}
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        for name in OUTPUTS:
            self.DeclareStateOutputPort(name, self._refs[name])
        self.DeclareStateOutputPort("runtime", self._core)
        self.DeclareAbstractOutputPort(
            "diagnostics",
            lambda: AbstractValue.Make({}),
            lambda context, out: out.set_value(
                context.get_abstract_state(self._core).get_value().diag.summary()
            ),
            prerequisites_of_calc={self.abstract_state_ticket(self._core)},
        )
        self.DeclareVectorOutputPort(
            "rejected_commands",
            1,
            lambda context, out: out.SetAtIndex(
                0, float(context.get_abstract_state(self._rejected).get_value())
            ),
            prerequisites_of_calc={self.abstract_state_ticket(self._rejected)},
        )

    def runtime(self, root_context) -> LocomotionCore:
        """The core in the diagram Context `root_context` (read-only: a view for overlays, tests)."""
        return self.GetOutputPort("runtime").Eval(self.GetMyContextFromRoot(root_context))

    def diagnostics(self, root_context) -> dict:
        """`PlannerDiagnostics.summary()` of the run in `root_context`."""
        return self.GetOutputPort("diagnostics").Eval(self.GetMyContextFromRoot(root_context))

    def rejected_commands(self, root_context) -> int:
        return int(
            self.GetOutputPort("rejected_commands").Eval(self.GetMyContextFromRoot(root_context))[0]
        )

    def _initialize(self, context, state):
        state.get_mutable_abstract_state(self._core).set_value(
            LocomotionCore(self.config, self.model.legs)
        )
        state.get_mutable_abstract_state(self._rejected).set_value(0)
        state.get_mutable_discrete_state(self._obs).SetZero()
        self._step(context, state, context.get_time())

    def _update(self, context, state):
        self._step(context, state, context.get_time() + self._period)

    def _step(self, context, state, t_ref: float):
        x = self._state_port.Eval(context)
        m = self.model
        if not np.all(np.isfinite(x)):
            return  # hold the last references; the WBC reports the bad state itself
        terms = self._terms.update(x[: m.nq], x[m.nq :])
        core = state.get_mutable_abstract_state(self._core).get_value()
        rejected = 0
        command = core.command_at(t_ref)
        if self._command_port.HasValue(context):
            v = self._command_port.Eval(context)
            if np.all(np.isfinite(v)):
                vx, vy, wz = np.clip(v, -self._command_limit, self._command_limit)
                command = Command(float(vx), float(vy), float(wz), command.gait)
            else:  # a bad command (a wire, a gamepad): stop, and count it
                rejected += 1
                command = Command(0.0, 0.0, 0.0, command.gait)
        if self._gait_port.HasValue(context):
            g = float(self._gait_port.Eval(context)[0])
            k = int(round(g)) if math.isfinite(g) else -1
            if 0 <= k < len(self.gait_names):
                command.gait = self.gait_names[k]
            elif not (math.isfinite(g) and g < 0):  # (negative: no request)
                rejected += 1
        if rejected:
            counter = state.get_mutable_abstract_state(self._rejected)
            counter.set_value(counter.get_value() + rejected)
        forces = self._foot_forces(context, state, terms)
        refs = core.step(t_ref, terms, command, forces).port_vectors()
        for name in OUTPUTS:
            state.get_mutable_discrete_state(self._refs[name]).set_value(refs[name])

    def _foot_forces(self, context, state, terms) -> dict | None:
        """Estimated foot forces from the measured joint torques (None: port not connected, a
        non-finite sample, or the observer's first tick); the observer's state is `_obs`."""
        if not self._torque_port.HasValue(context):
            return None
        memory = state.get_mutable_discrete_state(self._obs).get_mutable_value()
        tau = self._torque_port.Eval(context)
        if not np.all(np.isfinite(tau)):
            memory[:] = 0.0  # restart
            return None
        tau_u = np.zeros(self.model.nv)
        tau_u[self._tau_rows] = tau[[self.model.actuator_index[j] for j in self.model.joint_names]]
        ob = self._observer
        views = ob.state_views(memory, self.model.nv)
        started = views["running"][0] != 0.0
        observer_update(
            views,
            ob.rows,
            ob.groups.values(),
            ob.gain,
            context.get_time(),
            terms.M,
            terms.h,
            terms.u,
            tau_u,
        )
        if not started:
            return None
        r = views["r"]
        return {
            leg: observer_force(
                r[ob.groups[leg]],
                terms.J_feet_all[3 * i : 3 * i + 3],
                ob.limb_rows[leg],
                ob.damping,
            )
            for i, leg in enumerate(self.model.legs)
        }
