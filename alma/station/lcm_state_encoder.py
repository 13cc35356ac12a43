"""`StateEncoder`: the simulated robot's state as a `robot_state_t` message (robot side).

Inputs: the sim station's `estimated_state` and `measured_joint_torques`, its contact results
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
from alma.station.lcm_codec import state_message
from alma.station.lcmtypes import robot_state_t


class StateEncoder(LeafSystem):
    def __init__(self, model: RobotModel, plant, robot_instance, rate_hz: float):
        super().__init__()
        self.set_name("state_encoder")
        self._model = model
        self._rate = float(rate_hz)
        self._foot_body = {
            int(plant.GetFrameByName(frame, robot_instance).body().index()): i
            for i, frame in enumerate(model.foot_frames[leg] for leg in model.legs)
        }
        self._offset = self.DeclareNumericParameter(BasicVector([0.0]))
        self._state = self.DeclareVectorInputPort("estimated_state", model.nq + model.nv)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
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
        return state_message(
            self._model,
            utime=int(round(t * 1e6)),
            seq=int(round(t * self._rate)),
            x=self._state.Eval(context),
            joint_torques=self._tau.Eval(context),
            foot_contacts=self.foot_contacts(self._contacts.Eval(context)),
            mode=int(self._mode.Eval(context)[0]),
        )

    def _calc(self, context, output):
        output.set_value(self.message(context))
