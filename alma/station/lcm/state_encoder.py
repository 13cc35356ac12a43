"""`StateEncoder`: the simulated robot's state as a `robot_state_t` message (robot side).

Inputs: the sim station's raw sensors (`measured_imu`, `measured_joint_positions`,
`measured_joint_velocities`: optional, the sim station has them with `!Filter`;
`measured_joint_torques`), its `estimated_state` (sent as the robot's own base estimate when
`base_estimate`, `lcm.robot_base_estimate`), its contact results
(foot contact flags: a foot is in contact when any contact pair involves its body — the
simulated robot's "contact estimator") and the `CommandApplier`'s mode. The message is stamped
from the robot's clock, t + `clock_offset` (a numeric parameter, s): `utime` in µs and
`seq` = clock · rate (strictly increasing at the publishing rate). `alma robot-sim` starts the
physics at t = 0 and sets the offset to the time it spent waiting for the controller, so
its clock never goes back.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.robot.model import RobotModel
from alma.station.lcm.codec import state_message
from alma.station.lcm.lcmtypes import robot_state_t


class StateEncoder(LeafSystem):
    def __init__(
        self, model: RobotModel, plant, robot_instance, rate_hz: float, base_estimate: bool = False
    ):
        super().__init__()
        self.set_name("state_encoder")
        self._model = model
        self._rate = float(rate_hz)
        self._base_estimate = bool(base_estimate)
        self._foot_body = {
            int(plant.GetFrameByName(frame, robot_instance).body().index()): i
            for i, frame in enumerate(model.foot_frames[leg] for leg in model.legs)
        }
        self._offset = self.DeclareNumericParameter(BasicVector([0.0]))
        self._state = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        self._imu = self.DeclareVectorInputPort("measured_imu", 6)
        self._q_j = self.DeclareVectorInputPort("measured_joint_positions", model.n_joints)
        self._qd_j = self.DeclareVectorInputPort("measured_joint_velocities", model.n_joints)
        self._contacts = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self.DeclareAbstractOutputPort(
            "state", lambda: AbstractValue.Make(robot_state_t()), self._calc
        )

    def foot_contacts(self, results: ContactResults) -> np.ndarray:
        flags = np.zeros(len(self._model.legs))
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            for body in (int(info.bodyA_index()), int(info.bodyB_index())):
                if body in self._foot_body:
                    flags[self._foot_body[body]] = 1.0
        return flags

    def set_clock_offset(self, context, offset_s: float) -> None:
        context.get_mutable_numeric_parameter(self._offset).SetAtIndex(0, float(offset_s))

    def clock(self, context) -> float:
        """The robot's clock (s): context time + offset."""
        return context.get_time() + context.get_numeric_parameter(self._offset).GetAtIndex(0)

    def message(self, context) -> robot_state_t:
        t = self.clock(context)
        x = self._state.Eval(context)
        raw = self._q_j.HasValue(context)  # (the sim station has raw sensors with `!Filter`)
        if raw and not self._base_estimate:  # the joints as the encoders read them
            m, x = self._model, x.copy()
            x[m.joint_q_indices] = self._q_j.Eval(context)
            x[m.nq + np.asarray(m.joint_v_indices)] = self._qd_j.Eval(context)
        return state_message(
            self._model,
            utime=int(round(t * 1e6)),
            seq=int(round(t * self._rate)),
            x=x,
            joint_torques=self._tau.Eval(context),
            foot_contacts=self.foot_contacts(self._contacts.Eval(context)),
            mode=int(self._mode.Eval(context)[0]),
            imu=self._imu.Eval(context) if raw else None,
            base_estimate=self._base_estimate,
        )

    def _calc(self, context, output):
        output.set_value(self.message(context))
