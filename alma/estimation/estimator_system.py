"""`StateEstimator`: the base state estimator as a Drake LeafSystem (issue 15), 400 Hz.

Inputs, named as the robot's sensors: `measured_imu` (6: [f_S; ω_S], IMU frame),
`measured_joint_positions` and `measured_joint_velocities` (n, RobotModel.joint_names order),
`measured_joint_torques` (n, actuator order) and the planner's `contact_state` (5, the
references' layout: LF, RF, LH, RH, gripper; the feet are used; unconnected: four feet down).

Outputs: `estimated_state` [q; v] (the port the controllers read), `covariance_diagonal` (27,
δ's order, `estimator_layout.ERROR`), `estimator_status` (`estimator_layout.STATUS`: rejected
samples, slips, the χ²-gate streak, `diverged` with its reason code, `DIVERGED_REASONS`),
`foot_force_z` (4, the observer's normal forces the filter used), and `estimator_memory` (the
whole memory after this tick, `TICK` below: what the update stores).

**Timing.** The tick at t_k is computed in the output from the memory of t_{k−1} and the
inputs at t_k (direct feedthrough, cached; the contact schedule is the one stored at
t_{k−1}), so a 400 Hz reader at t_k (the WBC, the planner)
sees the estimate of t_k, not of t_{k−1}; the periodic update at t_k stores it. Between ticks
the outputs hold the last tick's estimate. The memory is discrete state (the Context's), the
initial one the estimate at the given (q0, v0) counted as tick 0 (the first tick predicts).
The pure tick is `EstimatorPipeline.step`; backend "native" (default: the compiled core) or
"python" (the numpy reference).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.estimation.estimator_layout import BOOK, MEMORY, NE, STATUS, EstimatorConfig, Layout
from alma.estimation.estimator_pipeline import EstimatorPipeline

FEET = 4  # contact_state's first entries (alma.control.references: LF, RF, LH, RH, gripper)
CONTACT_STATE_SIZE = 5


def tick_layout(memory_size: int, nx: int) -> Layout:
    """The `estimator_memory` output: the memory, then this tick's outputs."""
    return Layout(
        [
            ("memory", memory_size),
            ("state", nx),
            ("covariance_diagonal", NE),
            ("status", STATUS.size),
            ("foot_force_z", FEET),
        ]
    )


class StateEstimator(LeafSystem):
    def __init__(
        self,
        model,
        q0: np.ndarray,
        config: EstimatorConfig | None = None,
        backend: str = "native",
        v0: np.ndarray | None = None,
    ):
        super().__init__()
        self.set_name("state_estimator")
        self.pipeline = p = EstimatorPipeline(model, config, backend)
        self.config = p.config
        self._dt = 1.0 / p.config.rate_hz
        n, nx = model.n_joints, model.nq + model.nv
        self.tick = tick_layout(p.size, nx)
        self._imu = self.DeclareVectorInputPort("measured_imu", 6)
        self._q = self.DeclareVectorInputPort("measured_joint_positions", n)
        self._qd = self.DeclareVectorInputPort("measured_joint_velocities", n)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", n)
        self._contact = self.DeclareVectorInputPort("contact_state", CONTACT_STATE_SIZE)
        memory0 = p.initial_memory(
            np.asarray(q0, float), None if v0 is None else np.asarray(v0, float)
        )
        memory0[MEMORY.slice("book").start + BOOK.index("ticks")] = (
            1.0  # (q0, v0) is tick 0's estimate
        )
        self.initial_memory = memory0
        self._stored = self.DeclareDiscreteState(
            self._outputs(memory0, np.zeros(FEET))
        )  # the last tick's
        self._t_last = self.DeclareDiscreteState(np.zeros(1))  # the last tick's time
        self._schedule = self.DeclareDiscreteState(
            np.ones(FEET)
        )  # the planner's, stored at each tick
        # (not a prerequisite: the schedule of t_{k−1} serves the tick at t_k, so no reader of
        # the estimate can close an algebraic loop through the planner)
        deps = {
            self.input_port_ticket(port.get_index())
            for port in (self._imu, self._q, self._qd, self._tau)
        }
        deps |= {self.time_ticket(), self.xd_ticket()}
        self._tick_port = self.DeclareVectorOutputPort(
            "estimator_memory", self.tick.size, self._calc_tick, prerequisites_of_calc=deps
        )
        for port, name in (
            ("estimated_state", "state"),
            ("covariance_diagonal", "covariance_diagonal"),
            ("estimator_status", "status"),
            ("foot_force_z", "foot_force_z"),
        ):
            s = self.tick.slice(name)
            self.DeclareVectorOutputPort(
                port, s.stop - s.start, self._slice_of(name), prerequisites_of_calc=deps
            )
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _outputs(self, memory, forces, out=None) -> np.ndarray:
        out = out or self.pipeline.output(memory)
        return np.concatenate([memory, out.state, out.covariance_diagonal, out.status, forces])

    def _due(self, context) -> bool:
        """Is a tick due now (a period since the last one; not at t_0, tick 0's)?"""
        t_last = context.get_discrete_state(self._t_last).GetAtIndex(0)
        return context.get_time() - t_last > self._dt * (1.0 - 1e-6)

    def _calc_tick(self, context, output: BasicVector):
        stored = context.get_discrete_state(self._stored).value()
        if not self._due(context):  # between ticks: hold
            output.SetFromVector(stored)
            return
        schedule = context.get_discrete_state(self._schedule).value()
        memory, out, forces = self.pipeline.step(
            stored[self.tick.slice("memory")],
            context.get_time(),
            self._imu.Eval(context),
            self._q.Eval(context),
            self._qd.Eval(context),
            self._tau.Eval(context),
            schedule,
        )
        output.SetFromVector(self._outputs(memory, forces, out))

    def _slice_of(self, name: str):
        s = self.tick.slice(name)
        return lambda context, output: output.SetFromVector(self._tick_port.Eval(context)[s])

    def _update(self, context, state):
        schedule = (
            self._contact.Eval(context)[:FEET] if self._contact.HasValue(context) else np.ones(FEET)
        )
        if self._due(context):
            state.get_mutable_vector(self._stored).SetFromVector(self._tick_port.Eval(context))
            state.get_mutable_vector(self._t_last).SetFromVector([context.get_time()])
        state.get_mutable_vector(self._schedule).SetFromVector(
            np.where(np.isfinite(schedule), schedule, 0.0)
        )
