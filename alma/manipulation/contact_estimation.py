"""Contact forces on the feet and the gripper estimated from the measured joint torques (Fig. 9).

The equations of motion (Section II, Drake's floating-base layout u = [ω_WB; v_WB; q̇_j]),

    M(q) u̇ + h(q, u) = Sᵀτ_m + J_cᵀ λ,

hold the contact forces λ as the only unknown once τ_m is measured. Differentiating the measured
velocity for u̇ amplifies its noise, so we use the generalized-momentum observer (De Luca's
residual), which needs no u̇: with p = M u and ṗ = Sᵀτ_m − h + Ṁu + J_cᵀλ,

    r(t) = K_O [ p(t) − p(0) − ∫₀ᵗ (Sᵀτ_m − h + Ṁu + r) ds ],     ṙ = K_O (J_cᵀλ − r),

so r is J_cᵀλ through a first-order low-pass of bandwidth K_O (rad/s). Discretised over the
estimator period Δt with Ṁu ≈ (M_k − M_{k−1}) u_k / Δt (exact in the limit, and free since M is
computed every tick), p_k − p_{k−1} − (M_k − M_{k−1}) u_k = M_{k−1}(u_k − u_{k−1}), giving

    r_k = (1 − α) r_{k−1} + α [ M_{k−1}(u_k − u_{k−1})/Δt + h_{k−1} − Sᵀτ_m,k ],   α = K_O Δt ∈ (0, 1].

With τ_m,k the torque applied over the last period (Drake's sampled `net_actuation`, like a
torque sensor's reading) and M, h taken at the previous tick, the bracket is exactly the force
a discrete (semi-implicit) simulator applied; α = 1 is plain inverse dynamics.

The contact forces are then the least-squares solution of J_cᵀλ = r over the given contact set,
λ = [f_LF; f_RF; f_LH; f_RH (3 each, W); λ_G = [moment; force] at G (W)] — the layout of the
WBC's λ* (`contact_wrenches`), the environment's forces on the robot. The base rows of J_cᵀ give
6 redundant equations, so `residual` = r − J_cᵀλ measures what the contact model cannot explain
(an unexpected contact, a model error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem, ValueProducer

from alma.control.terms import DynamicsTerms
from alma.estimation.limb_observer import momentum_observer_step
from alma.robot.model import RobotModel, load_robot_model

FOOT_DIM, GRIPPER_DIM = 3, 6


def observer_gain_fraction(gain: float, dt: float) -> float:
    """α = K_O Δt, checked to lie in (0, 1] (a stable, non-overshooting discrete filter)."""
    alpha = gain * dt
    if not 0.0 < alpha <= 1.0:
        raise ValueError(
            f"observer gain K_O = {gain} 1/s at Δt = {dt} s gives K_O Δt = {alpha}: need 0 < K_O Δt ≤ 1"
        )
    return alpha


observer_step = momentum_observer_step  # (one implementation: alma.estimation.limb_observer)


def generalized_actuation(model: RobotModel) -> np.ndarray:
    """Sᵀ (nv × n_τ): measured torques (actuator order) -> generalized forces."""
    S_T = np.zeros((model.nv, model.n_joints))
    for j in model.joint_names:
        S_T[model.v_start[j], model.actuator_index[j]] = 1.0
    return S_T


@dataclass
class ContactEstimate:
    forces: np.ndarray  # (3·n_feet + 6,) λ, zero for limbs not in contact
    residual: np.ndarray  # (nv,) r − J_cᵀλ
    rank: int  # rank of the stacked J_cᵀ
    unknowns: int  # its column count (full rank = unknowns)


def solve_contact_forces(r, jacobians: list[np.ndarray], in_contact) -> ContactEstimate:
    """λ = argmin ‖J_cᵀλ − r‖ over the limbs in contact; `jacobians` are the limbs' (d × nv)
    contact Jacobians in λ order (feet 3 rows, gripper 6), `in_contact` one flag per limb."""
    r = np.asarray(r, float)
    if len(jacobians) != len(in_contact):
        raise ValueError(f"{len(jacobians)} contact Jacobians but {len(in_contact)} contact flags")
    sizes = [J.shape[0] for J in jacobians]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    forces = np.zeros(starts[-1])
    active = [i for i, c in enumerate(in_contact) if c]
    if not active:
        return ContactEstimate(forces, r.copy(), 0, 0)
    Jc_T = np.hstack([jacobians[i].T for i in active])
    lam, _, rank, _ = np.linalg.lstsq(Jc_T, r, rcond=None)
    k = 0
    for i in active:
        forces[starts[i] : starts[i + 1]] = lam[k : k + sizes[i]]
        k += sizes[i]
    return ContactEstimate(forces, r - Jc_T @ lam, int(rank), Jc_T.shape[1])


class ContactJacobians:
    """The limbs' contact Jacobians in W on the controller's model: each foot at its sole point
    (the foot sphere's lowest point, r_c = r_centre − ρ e_z, for flat ground) and the gripper's
    spatial Jacobian [ω; v] at G. Also M and h, via `DynamicsTerms` (`mass_scales`: the
    controller side's model errors, as the WBC's)."""

    def __init__(self, plant, model: RobotModel, mass_scales: dict | None = None):
        self.terms = DynamicsTerms(plant, model, mass_scales)
        self._plant = plant
        self._feet = [plant.GetFrameByName(model.foot_frames[leg]) for leg in model.legs]
        self._centre = np.array(model.foot_sphere_center, float)
        self._radius = float(model.foot_radius)

    def update(self, q, u) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """(M, h, [J_LF, J_RF, J_LH, J_RH, J_G]) at (q, u): only these (the queries of
        `DynamicsTerms.update` that give them, the same numbers; not its ~15 others)."""
        M, h = self.dynamics(q, u)
        return M, h, self._jacobians()

    def dynamics(self, q, u) -> tuple[np.ndarray, np.ndarray]:
        """(M, h) at (q, u)."""
        tr, plant = self.terms, self._plant
        ctx = tr.context
        x = tr._x
        x[: q.shape[0]] = q
        x[q.shape[0] :] = u
        plant.SetPositionsAndVelocities(ctx, x)
        M = plant.CalcMassMatrix(ctx)
        g = tr._gravity @ M[3:6]  # (τ_g = M[3:6]ᵀ g: gravity acts through the COM)
        g *= -1.0
        h = plant.CalcBiasTerm(ctx) + g
        return M, h

    def jacobians(self, q) -> list[np.ndarray]:
        """[J_LF, J_RF, J_LH, J_RH, J_G] at q (kinematics only: the velocities do not enter)."""
        self._plant.SetPositions(self.terms.context, q)
        return self._jacobians()

    def _jacobians(self) -> list[np.ndarray]:
        tr, plant = self.terms, self._plant
        ctx, W = tr.context, plant.world_frame()
        jacobians = []
        for frame in self._feet:
            R_WF = frame.CalcPoseInWorld(ctx).rotation()
            p_sole = self._centre + R_WF.inverse() @ np.array([0.0, 0.0, -self._radius])
            jacobians.append(
                self._plant.CalcJacobianTranslationalVelocity(
                    ctx, JacobianWrtVariable.kV, frame, p_sole, W, W
                )
            )
        jacobians.append(
            plant.CalcJacobianSpatialVelocity(
                ctx, JacobianWrtVariable.kV, tr._gripper, tr._zero3, W, W
            )
        )
        return jacobians


class ContactForceEstimator(LeafSystem):
    """The momentum observer + least-squares contact forces, as a periodic update at `rate_hz`.

    Inputs: `estimated_state` (nq + nv), `measured_joint_torques` (n_τ, actuator order),
    `contact_state` (5: LF, RF, LH, RH, gripper; unconnected = `contacts`). With
    `always_gripper` (default) the gripper wrench is always estimated, whatever its flag: the
    gripper is where the robot interacts (a payload, a human's pull, a door handle), and a free
    gripper simply estimates ≈ 0.
    Outputs: `contact_forces` (18, λ as above), `generalized_contact_force` (nv, r ≈ J_cᵀλ),
    `status` (3): [observer running (0 until the first finite sample), ‖r − J_cᵀλ‖ (N or N·m),
    ticks skipped for non-finite inputs]. Non-finite inputs hold the last estimate.
    `mass_scales`: per-body mass factors of the controller side's model (`DynamicsTerms`).
    """

    def __init__(
        self,
        rate_hz: float = 400.0,
        gain: float = 50.0,
        contacts=(True, True, True, True, True),
        always_gripper: bool = True,
        mass_scales: dict | None = None,
    ):
        super().__init__()
        self.set_name("contact_force_estimator")
        plant, _, model = load_robot_model()
        self.model = model
        self.dt = 1.0 / rate_hz
        self._alpha = observer_gain_fraction(gain, self.dt)
        n_limbs = len(model.legs) + 1
        if len(contacts) != n_limbs:
            raise ValueError(
                f"contacts needs {n_limbs} flags (feet {model.legs} and the gripper), got {contacts}"
            )
        self._contacts = tuple(bool(c) for c in contacts)
        self._always_gripper = bool(always_gripper)
        self._jac = ContactJacobians(plant, model, mass_scales)
        self._S_T = generalized_actuation(model)
        nv, n_lambda = model.nv, FOOT_DIM * len(model.legs) + GRIPPER_DIM
        self._x = self.DeclareVectorInputPort("estimated_state", model.nq + nv)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", model.n_joints)
        self._contact = self.DeclareVectorInputPort("contact_state", n_limbs)
        # The observer's memory: [r; u_{k−1}; h_{k−1}; vec(M_{k−1})] (M is 24 × 24: cheap to copy).
        self._memory = self.DeclareDiscreteState(3 * nv + nv * nv)
        self._r = self.DeclareDiscreteState(nv)
        self._status = self.DeclareDiscreteState(3)  # (status[1] unused: the output's)
        # What the last update's least squares is solved on: [solved; contact flags; q]. The
        # observer runs at every update; λ is solved only when an output is read (a Drake cache
        # entry: the readers sample at 100-400 Hz, the observer at the plant's 1 kHz).
        self._n_limbs = n_limbs
        self._solve = self.DeclareDiscreteState(1 + n_limbs + model.nq)
        self._estimate = self.DeclareCacheEntry(
            "estimate",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_estimate),
            {self.discrete_state_ticket(self._solve), self.discrete_state_ticket(self._r)},
        )
        # No initialization event: before the plant's first step its sampled torques read 0.
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "contact_forces",
            n_lambda,
            lambda context, out: out.SetFromVector(self._estimate.Eval(context)[0]),
            prerequisites_of_calc={self._estimate.ticket()},
        )
        self.DeclareStateOutputPort("generalized_contact_force", self._r)
        self.DeclareVectorOutputPort(
            "status",
            3,
            self._calc_status,
            prerequisites_of_calc={
                self._estimate.ticket(),
                self.discrete_state_ticket(self._status),
            },
        )
        self._n_lambda = n_lambda

    def _update(self, context, state):
        nq, nv = self.model.nq, self.model.nv
        x, tau = self._x.Eval(context), self._tau.Eval(context)
        status = context.get_discrete_state(self._status).get_value().copy()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(tau))):
            status[2] += 1
            state.get_mutable_vector(self._status).SetFromVector(status)
            return
        q, u = x[:nq], x[nq:]
        M, h = self._jac.dynamics(q, u)
        memory = context.get_discrete_state(self._memory).get_value()
        if status[0] > 0.5:
            r_prev, u_prev, h_prev = memory[:nv], memory[nv : 2 * nv], memory[2 * nv : 3 * nv]
            M_prev = memory[3 * nv :].reshape(nv, nv)
            r = observer_step(
                r_prev, M_prev, h_prev, u_prev, u, self._S_T @ tau, self._alpha, self.dt
            )
            flags = np.asarray(self._in_contact(context), float)
            state.get_mutable_vector(self._solve).SetFromVector(np.concatenate([[1.0], flags, q]))
            state.get_mutable_vector(self._r).SetFromVector(r)
        else:
            r = np.zeros(nv)  # the observer starts at rest: r(0) = 0
            status[0] = 1.0
        state.get_mutable_vector(self._memory).SetFromVector(np.concatenate([r, u, h, M.ravel()]))
        state.get_mutable_vector(self._status).SetFromVector(status)

    def _calc_estimate(self, context, value) -> None:
        """(λ, ‖r − J_cᵀλ‖) of the last update (zeros before its first solve)."""
        v = context.get_discrete_state(self._solve).get_value()
        if v[0] < 0.5:
            value.set_value((np.zeros(self._n_lambda), 0.0))
            return
        n = self._n_limbs
        flags = tuple(bool(f > 0.5) for f in v[1 : 1 + n])
        r = context.get_discrete_state(self._r).get_value()
        estimate = solve_contact_forces(r, self._jac.jacobians(v[1 + n :]), flags)
        value.set_value((estimate.forces, float(np.linalg.norm(estimate.residual))))

    def _calc_status(self, context, out) -> None:
        status = context.get_discrete_state(self._status).get_value().copy()
        status[1] = self._estimate.Eval(context)[1]
        out.SetFromVector(status)

    def _in_contact(self, context) -> tuple[bool, ...]:
        flags = self._contacts
        if self._contact.HasValue(context):
            c = self._contact.Eval(context)
            flags = tuple(bool(v > 0.5) if np.isfinite(v) else d for v, d in zip(c, self._contacts))
        return flags[:-1] + (flags[-1] or self._always_gripper,)
