"""The simulated drives' speed limit, as real drives have one.

Drake enforces neither the description's joint velocity limits v_lim (Jaco2 0.63 / 0.84 rad/s,
the legs 15 rad/s) nor any torque-speed curve: a simulated joint would spin as fast as its
torque takes it. A real drive does not let it: its motor's back-EMF grows with the speed, so
the torque it can produce falls to zero at its no-load speed and turns into a brake beyond it,
whatever drives the joint (its own command, gravity on a payload, a push through a contact),
up to the current limit τ_max. The model is the stiff limit of that curve: a velocity-limit
constraint applied to the torque, at every plant step Δt:

    q̇⁺ = q̇ + Δt q̈,  M q̈ = Sᵀτ + τ_g − C(q, q̇) q̇ + J_cᵀλ,  J_c q̈ + J̇_c q̇ = 0

is the speed one step ahead under the command τ, with M, τ_g and C those of the station's
plant: the bodies welded to the robot (a payload at the gripper) are in them, and so is a free
body the gripper holds by a weld constraint while it is held (payload_human's box). J_c are
the stance feet (those that pressed on something in the plant's last step, from its contact
results), held still; the other feet and the base are free. Where a joint
beyond KNEE · v_lim now would exceed TARGET · v_lim at q̇⁺, the torques of those joints O are
changed, together, by what brings them back to TARGET · v_lim (Δq̇⁺_O = Δt (M⁻¹)_OO Δτ_O: a
deadbeat brake, stable however light the link), bounded by ±τ_max (the command itself
saturated at ±τ_max first; repeated up to 3 times as the set grows). TARGET < 1 is the margin
for what the prediction leaves out: the feet's compliance and slip, a grasped handle's door,
the joints' coupling within the step (with the last step's measured surprise added instead,
the brake rings: its own effect is in it). Only joints already fast are braked:
a slow joint pushing on a contact is never touched, and a joint kicked from below the knee past
v_lim in one step (an impact, a full-torque step from rest) is braked from the next step on.

A command that keeps every joint within TARGET · v_lim passes unchanged, bit for bit.
`DriveLimits` applies the model between the station's `actuation` input (after the latency:
where the torque reaches the motor) and the plant, reading the plant's true state;
`measured_joint_torques` (the plant's net actuation) then reports what the drives produced.
The LCM robot-sim drives the same station, so it saturates alike.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from alma.robot.model import RobotModel, load_robot_model

KNEE = 0.5  # speed ratio |q̇| / v_lim beyond which a joint's drive limits its speed
# the speed ratio a braking drive holds: below 1 by the prediction's one-step error (measured on
# reach_ground's wrist: up to 0.2 v_lim per step from the feet's contact forces; 0.97 left 74
# violations in its first 8 s, 0.93 29, 0.9 one)
TARGET = 0.9
STANCE_FORCE = 1.0  # N: a foot pressing this hard holds still in the prediction
CARRIED_TOL = (0.003, 0.03)  # m, rad: a grasped free body this close to its weld pose is carried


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
    """actuation (n, actuator order) + state (the robot's [q; v]) -> actuation the plant gets.

    The prediction q̇⁺ uses the station's plant (`plant`, `robot`; default: the robot alone), so
    the bodies welded to the robot (a payload at the gripper) are in its M and τ_g. A free body
    the gripper holds by a weld constraint (`carried`: its body, grasped at its initial pose
    relative to the gripper's body) is added as if welded while it is where the weld holds it
    (within CARRIED_TOL of it; the `body_poses` input): M += Jᵀ M_B J, τ_g += Jᵀ F_g, with J the
    spatial velocity Jacobian of the body's frame moving with the gripper (its J̇v left out)."""

    def __init__(self, model: RobotModel, time_step: float, plant=None, robot=None, carried=()):
        super().__init__()
        names = model.joint_names
        self._act = np.array([model.actuator_index[j] for j in names])
        self._v = np.array([model.v_start[j] for j in names])
        self._nq = model.nq
        self._tau_max = np.asarray(model.effort_limit, float)
        self._v_lim = np.asarray(model.v_limit, float)
        self._dt = float(time_step) if time_step > 0 else 1e-3  # (a continuous plant: 1 ms)
        if plant is None:  # the robot alone
            plant, robot, _ = load_robot_model()
        # a scratch Context of the plant for the prediction (nothing is kept in it from one
        # evaluation to the next); the robot's velocities' places in the plant's v
        self._plant, self._robot = plant, robot
        self._scratch = plant.CreateDefaultContext()
        probe = np.arange(1.0, model.nv + 1.0)
        plant.SetVelocities(self._scratch, robot, probe)
        full = plant.GetVelocities(self._scratch)
        self._rv = np.array([int(np.flatnonzero(full == k)[0]) for k in probe])
        n = len(names)
        self._tau = self.DeclareVectorInputPort("actuation", n)
        self._state = self.DeclareVectorInputPort("state", model.nq + model.nv)
        self._carried = []  # (body, gripper body, X_AB at the grasp)
        if carried:
            d = plant.CreateDefaultContext()
            A = plant.GetFrameByName(model.gripper_frame, robot).body()
            for body in carried:
                X_AB = A.EvalPoseInWorld(d).inverse() @ body.EvalPoseInWorld(d)
                self._carried.append((body, A, X_AB))
            self._poses = self.DeclareAbstractInputPort(
                "body_poses", plant.get_body_poses_output_port().Allocate()
            )
        # the feet: their bodies, frames and contact points (the sphere centres)
        self._feet = [
            (int(plant.GetBodyByName(f, robot).index()), plant.GetFrameByName(f, robot))
            for f in (model.foot_frames[leg] for leg in model.legs)
        ]
        self._foot_point = np.asarray(model.foot_sphere_center, float)
        self._contacts = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("actuation", n, self._calc)

    def _predict(self, x: np.ndarray, tau_j: np.ndarray, context=None):
        """(q̇⁺ of the joints under the joint torques `tau_j` without contact or constraint
        forces, the joints' block of M⁻¹)."""
        p, c, rv = self._plant, self._scratch, self._rv
        p.SetPositionsAndVelocities(c, self._robot, x)
        M = p.CalcMassMatrix(c)[np.ix_(rv, rv)]
        f = (p.CalcGravityGeneralizedForces(c) - p.CalcBiasTerm(c))[rv]
        if self._carried and context is not None:
            poses = self._poses.Eval(context)
            for body, A, X_AB in self._carried:
                M, f = self._add_carried(M, f, poses[int(body.index())], body, A, X_AB)
        M_inv = np.linalg.inv(M)
        f[self._v] += tau_j
        a = M_inv @ f
        stance = self._stance(context) if context is not None else []
        if stance:  # the stance feet held still: q̈ = M⁻¹(f + Jᵀλ), J q̈ + J̇v = 0
            W = p.world_frame()
            Jc = np.vstack(
                [
                    p.CalcJacobianTranslationalVelocity(
                        c, JacobianWrtVariable.kV, F, self._foot_point, W, W
                    )[:, rv]
                    for F in stance
                ]
            )
            bias = np.concatenate(
                [
                    p.CalcBiasTranslationalAcceleration(
                        c, JacobianWrtVariable.kV, F, self._foot_point, W, W
                    ).ravel()
                    for F in stance
                ]
            )
            MJ = M_inv @ Jc.T
            K = MJ @ np.linalg.inv(Jc @ MJ + 1e-9 * np.eye(len(Jc)))
            a = a - K @ (Jc @ a + bias)
            M_inv = M_inv - K @ MJ.T
        J = self._v
        return x[self._nq :][J] + self._dt * a[J], M_inv[np.ix_(J, J)]

    def _stance(self, context) -> list:
        """The feet's frames that pressed on something in the plant's last step."""
        results = self._contacts.Eval(context)
        touching = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if np.linalg.norm(info.contact_force()) > STANCE_FORCE:
                touching.update((int(info.bodyA_index()), int(info.bodyB_index())))
        return [F for body, F in self._feet if body in touching]

    def _add_carried(self, M, f, X_WB_now, body, A, X_AB):
        """M, f with `body` welded to A at X_AB, if it is there now (else unchanged)."""
        p, c, rv = self._plant, self._scratch, self._rv
        X_WB = A.EvalPoseInWorld(c) @ X_AB
        err = X_WB.inverse() @ X_WB_now
        angle = np.arccos(np.clip((np.trace(err.rotation().matrix()) - 1.0) / 2.0, -1.0, 1.0))
        if np.linalg.norm(err.translation()) > CARRIED_TOL[0] or angle > CARRIED_TOL[1]:
            return M, f
        J = p.CalcJacobianSpatialVelocity(
            c,
            JacobianWrtVariable.kV,
            A.body_frame(),
            X_AB.translation(),
            p.world_frame(),
            p.world_frame(),
        )[:, rv]
        I_B = body.default_spatial_inertia().ReExpress(X_WB.rotation())  # about Bo, in W
        m, p_BoBcm = I_B.get_mass(), I_B.get_com()
        g = p.gravity_field().gravity_vector()
        F = np.concatenate([np.cross(p_BoBcm, m * g), m * g])  # gravity's wrench about Bo
        return M + J.T @ I_B.CopyToFullMatrix6() @ J, f + J.T @ F

    def _calc(self, context, output: BasicVector) -> None:
        tau = self._tau.Eval(context)
        x = self._state.Eval(context)
        qd = x[self._nq :][self._v]
        if not (np.abs(qd) > KNEE * self._v_lim).any():
            output.SetFromVector(tau)
            return
        qd_next, inv_inertia = self._predict(x, tau[self._act], context)
        # (only the joints beyond the knee are braked: a slow joint, e.g. pushing on a contact,
        # passes)
        held = TARGET * self._v_lim
        slow = np.abs(qd) <= KNEE * self._v_lim
        qd_next[slow] = np.clip(qd_next[slow], -held[slow], held[slow])
        limited = drive_torque(
            tau[self._act], qd, qd_next, inv_inertia, self._dt, self._tau_max, held
        )
        out = np.array(tau, float)
        out[self._act] = limited
        output.SetFromVector(out)


def add_drive_limits(builder, plant, robot, model: RobotModel, actuation, carried=()):
    """A `DriveLimits` in front of `actuation` (the plant's actuation input, or the input of
    what feeds it), `carried` the free bodies the gripper holds from the start by a weld
    constraint; returns the port that now takes the command."""
    drives = builder.AddNamedSystem(
        "drive_limits", DriveLimits(model, plant.time_step(), plant, robot, carried)
    )
    builder.Connect(plant.get_state_output_port(robot), drives.GetInputPort("state"))
    if carried:
        builder.Connect(plant.get_body_poses_output_port(), drives.GetInputPort("body_poses"))
    builder.Connect(plant.get_contact_results_output_port(), drives.GetInputPort("contact_results"))
    builder.Connect(drives.GetOutputPort("actuation"), actuation)
    return drives.GetInputPort("actuation")
