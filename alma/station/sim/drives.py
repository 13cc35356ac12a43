"""The simulated drives' speed limit, as real drives have one.

Drake enforces neither the description's joint velocity limits v_lim (Jaco2 0.63 / 0.84 rad/s,
the legs 15 rad/s) nor any torque-speed curve: a simulated joint would spin as fast as its
torque takes it. A real drive's speed controller does not let it. The model (a velocity-limit
constraint, applied to the torque), at every plant step Δt:

    q̇⁺ = q̇ + Δt M⁻¹ (Sᵀτ + τ_g − C(q, q̇) q̇)         (the robot alone, free-floating)

is the speed one step ahead under the command τ. Where a joint beyond KNEE · v_lim now would
exceed v_lim at q̇⁺, the torques of those joints O are changed, together, by what brings them
back to v_lim (Δq̇⁺_O = Δt (M⁻¹)_OO Δτ_O: a deadbeat brake, stable however light the link),
bounded by ±τ_max (the command itself saturated at ±τ_max first; repeated up to 3 times as the
set grows). The prediction leaves out the contact forces (with them, their one-step lag makes
the brake ring), so only joints already fast are braked: a slow joint pushing on a contact is
never touched, and a joint kicked from below the knee past v_lim in one step (an impact, a
full-torque step from rest) is braked from the next step on.

A command that keeps every joint within its limit passes unchanged, bit for bit. `DriveLimits`
applies the model between the station's `actuation` input (after the latency: where the torque
reaches the motor) and the plant, reading the plant's true state; `measured_joint_torques`
(the plant's net actuation) then reports what the drives produced. The LCM robot-sim drives the
same station, so it saturates alike.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.robot.model import RobotModel, load_robot_model

KNEE = 0.5  # speed ratio |q̇| / v_lim beyond which a joint's drive limits its speed


def drive_torque(
    tau: np.ndarray,
    qd: np.ndarray,
    qd_next: np.ndarray,
    inv_inertia: np.ndarray,
    dt: float,
    tau_max: np.ndarray,
    v_lim: np.ndarray,
) -> np.ndarray:
    """The torque the drives produce for the command `tau` (joint order): `qd` the speeds now,
    `qd_next` the speeds one step `dt` ahead under `tau`, `inv_inertia` the joints' block of
    M⁻¹ (1 × 1 for one joint)."""
    over = np.abs(qd_next) > v_lim
    if not over.any():
        return tau
    out = np.array(tau, float)
    W = dt * np.atleast_2d(inv_inertia)  # Δq̇⁺ = Δt M⁻¹ Δτ (the whole block: joints couple)
    # (the drive saturates the command first, which changes the prediction)
    t = np.clip(out, -tau_max, tau_max)
    ahead = qd_next + W @ (t - out)
    for _ in range(3):  # the joints beyond the limit brought back to it, together
        over = np.abs(ahead) > v_lim * (1.0 + 1e-9)
        if not over.any():
            break
        target = np.clip(ahead, -v_lim, v_lim)
        o = np.flatnonzero(over)
        dtau = np.linalg.solve(W[np.ix_(o, o)], target[o] - ahead[o])
        new = np.clip(t[o] + dtau, -tau_max[o], tau_max[o])
        ahead += W[:, o] @ (new - t[o])
        t[o] = new
    changed = t != out
    out[changed] = t[changed]
    return out


class DriveLimits(LeafSystem):
    """actuation (n, actuator order) + state (the robot's [q; v]) -> actuation the plant gets."""

    def __init__(self, model: RobotModel, time_step: float):
        super().__init__()
        names = model.joint_names
        self._act = np.array([model.actuator_index[j] for j in names])
        self._v = np.array([model.v_start[j] for j in names])
        self._nq = model.nq
        self._tau_max = np.asarray(model.effort_limit, float)
        self._v_lim = np.asarray(model.v_limit, float)
        self._dt = float(time_step) if time_step > 0 else 1e-3  # (a continuous plant: 1 ms)
        # the robot alone, for the prediction (its own scratch Context: nothing is kept in it
        # from one evaluation to the next)
        self._plant, _, _ = load_robot_model()
        self._scratch = self._plant.CreateDefaultContext()
        n = len(names)
        self._tau = self.DeclareVectorInputPort("actuation", n)
        self._state = self.DeclareVectorInputPort("state", model.nq + model.nv)
        self.DeclareVectorOutputPort("actuation", n, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        tau = self._tau.Eval(context)
        x = self._state.Eval(context)
        v = x[self._nq :]
        qd = v[self._v]
        if not (np.abs(qd) > KNEE * self._v_lim).any():
            output.SetFromVector(tau)
            return
        p, c = self._plant, self._scratch
        p.SetPositionsAndVelocities(c, x)
        M_inv = np.linalg.inv(p.CalcMassMatrix(c))
        f = p.CalcGravityGeneralizedForces(c) - p.CalcBiasTerm(c)
        f[self._v] += tau[self._act]
        J = self._v
        qd_next = qd + self._dt * (M_inv @ f)[J]
        inv_inertia = M_inv[np.ix_(J, J)]
        # (only the joints beyond the knee are braked: a slow joint, e.g. pushing on a contact
        # that the free-floating prediction does not see, passes)
        slow = np.abs(qd) <= KNEE * self._v_lim
        qd_next[slow] = np.clip(qd_next[slow], -self._v_lim[slow], self._v_lim[slow])
        limited = drive_torque(
            tau[self._act], qd, qd_next, inv_inertia, self._dt, self._tau_max, self._v_lim
        )
        out = np.array(tau, float)
        out[self._act] = limited
        output.SetFromVector(out)


def add_drive_limits(builder, plant, robot, model: RobotModel, actuation):
    """A `DriveLimits` in front of `actuation` (the plant's actuation input, or the input of
    what feeds it); returns the port that now takes the command."""
    drives = builder.AddNamedSystem("drive_limits", DriveLimits(model, plant.time_step()))
    builder.Connect(plant.get_state_output_port(robot), drives.GetInputPort("state"))
    builder.Connect(drives.GetOutputPort("actuation"), actuation)
    return drives.GetInputPort("actuation")
