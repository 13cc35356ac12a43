"""The compiled whole-body controller (`alma._native.WholeBodyCore`) behind a thin wrapper.

`NativeWholeBodyControl(plant, model, config)` is the tick of `wbc.WholeBodyControl` in C++ as
a *pure* step: ``step(q, u, refs, tau_measured, now, memory) -> (WbcOutput, memory)``. All the
controller's persistent state (hold posture, last τ, over-speed counter, speed spikes, tick
count, the arm observer's t, M rows, h, u and residual r, the payload estimate m̂, ĉ, N, b, t)
is the flat float64 `memory` vector, laid out by name (`memory_layout`: name -> slice), so that
the LeafSystem can keep it in its Context. Caches that depend only on configuration (the
assembled task structures per contact pattern) live in the C++ object.

`NativeWholeBodyControlAdapter` keeps the memory itself and has today's stateful
``step(q, u, refs, tau_measured=None, now=None)``: it stands in for `WholeBodyControl` (tick by
tick comparisons in tests; the LeafSystem keeps the memory in its Context instead).

Arguments are checked at the boundary: a wrong dtype or shape raises TypeError / ValueError
naming the argument, and a non-finite `memory` raises ValueError. Non-finite state, references
or measured torques follow the reference's semantics (the fallback, or the last command in place
of the torques), never a crash.
"""

from __future__ import annotations

import time

import numpy as np

from alma.control.native_model import load_native, robot_index, scaled_urdf
from alma.control.references import WbcReferences
from alma.control.terms import DynamicsTerms
from alma.control.wbc import WbcOutput, model_mass_scales
from alma.control.wbc_config import TASK_NAMES, TaskGains, Wbc
from alma.control.wbc_stateful import PayloadView
from alma.robot.model import RobotModel

REFS_SIZE = (
    89  # contact 5, com 9, torso 13, feet 36, gripper 19, wrench 6, mode 1 (PORT_SIZES order)
)


def config_dict(config: Wbc) -> dict:
    """The `!Wbc` config as the core takes it (gains resolved for every task)."""
    gains = {}
    for name in TASK_NAMES:
        g = config.gains.get(name, TaskGains())
        gains[name] = {
            "weight": float(g.weight),
            "kp": [float(x) for x in g.kp],
            "kd": [float(x) for x in g.kd],
        }
    p = config.payload
    return {
        "rate_hz": float(config.rate_hz),
        "levels": [list(level) for level in config.levels],
        "gains": gains,
        "friction_coefficient": float(config.friction_coefficient),
        "inner_pyramid": bool(config.inner_pyramid),
        "min_normal_force": float(config.min_normal_force),
        "sigma_min": float(config.sigma_min),
        "torque_clamp": bool(config.torque_clamp),
        "joint_speed_limit_fraction": float(config.joint_speed_limit_fraction),
        "regularization": float(config.regularization),
        "torso_adaptation": bool(config.torso_adaptation),
        "adaptation_min_norm_yaw": config.adaptation_yaw_ratio is None,
        "adaptation_yaw_ratio": float(config.adaptation_yaw_ratio or 0.0),
        "abort_joint_speed": float(config.abort_joint_speed),
        "abort_after_ticks": int(config.abort_after_ticks),
        "abort_tilt": float(config.abort_tilt),
        "solver_error_ticks": int(config.solver_error_ticks),
        "arm_yield_residual": float(config.arm_yield_residual),
        "arm_yield_error_m": float(config.arm_yield_error_m),
        "arm_yield_error_rad": float(config.arm_yield_error_rad),
        "payload": {
            "enabled": bool(p.enabled),
            "until_s": float(p.until_s),
            "observer_gain": float(p.observer_gain),
            "time_constant_s": float(p.time_constant_s),
            "max_mass_kg": float(p.max_mass_kg),
            "max_offset_m": float(p.max_offset_m),
        },
    }


def pack_references(r: WbcReferences) -> np.ndarray:
    """The references as the core's flat vector (the reference ports in PORT_SIZES order)."""
    f, g = r.feet, r.gripper_p
    R = r.gripper_R
    return np.concatenate(
        (
            r.contact,
            r.com.p,
            r.com.v,
            r.com.a,
            r.height,
            r.torso.quat,
            r.torso.w,
            r.torso.dw,
            f[0].p,
            f[0].v,
            f[0].a,
            f[1].p,
            f[1].v,
            f[1].a,
            f[2].p,
            f[2].v,
            f[2].a,
            f[3].p,
            f[3].v,
            f[3].a,
            g.p,
            R.quat,
            R.w,
            g.v,
            R.dw,
            g.a,
            r.gripper_wrench,
            (float(r.gripper_mode),),
        ),
        dtype=float,
    )


def _output(res, t_wrap: float, nj: int, nv: int) -> tuple[WbcOutput, np.ndarray]:
    flat, status, message, solve_s, clamped, times, levels, paths, memory = res
    t_terms, t_tasks, t_solve, t_total = times
    if paths is None:
        timing = {"total": t_total + t_wrap, "core": t_total}
    else:
        timing = {
            "total": t_total + t_wrap,
            "core": t_total,
            "terms": t_terms,
            "tasks": t_tasks,
            "levels": levels,
            "paths": paths,
            "solve": t_solve,
        }
    w = nj + 18
    e = w + nv + len(TASK_NAMES)
    return WbcOutput(
        tau=flat[:nj],
        tau_demand=flat[e : e + nj],
        wrenches=flat[nj:w],
        udot=flat[w : w + nv],
        status=status,
        message=message,
        solve_time_s=solve_s,
        task_errors=flat[w + nv : e],
        clamped=clamped,
        timing=timing,
    ), memory


class NativeWholeBodyControl:
    """The WBC tick in C++ as a pure step over a named memory vector (module docstring)."""

    def __init__(self, plant, model: RobotModel, config: Wbc):
        """(An unknown task name in `config.levels` raises ValueError from the core.)"""
        self.model, self.config = model, config
        self.mass_scales = model_mass_scales(plant, config)
        native = load_native()
        if tuple(native.task_names()) != TASK_NAMES:  # (the registry follows wbc_config.TASK_NAMES)
            raise RuntimeError(
                f"alma._native's tasks {native.task_names()} differ from {TASK_NAMES}"
            )
        self.core = native.WholeBodyCore(
            scaled_urdf(model.urdf, self.mass_scales), robot_index(model), config_dict(config)
        )
        self.memory_layout = {name: slice(o, o + n) for name, (o, n) in self.core.memory_layout}
        self.memory_size = int(self.core.memory_size)
        self._nj, self._nv = model.n_joints, model.nv

    def initial_memory(self) -> np.ndarray:
        """Memory before the first tick: hold the nominal joint posture, nothing observed yet."""
        return self.core.initial_memory()

    def memory_view(self, memory: np.ndarray) -> dict[str, np.ndarray]:
        """Named views (no copies) of a memory vector."""
        return {name: memory[s] for name, s in self.memory_layout.items()}

    def step(
        self, q, u, refs: WbcReferences, tau_measured, now, memory
    ) -> tuple[WbcOutput, np.ndarray]:
        """One tick; `tau_measured` None: the last command; `now` None: ticks / rate."""
        t0 = time.perf_counter()
        r = pack_references(refs)
        t1 = time.perf_counter()
        return _output(
            self.core.step(q, u, r, tau_measured, now, memory), t1 - t0, self._nj, self._nv
        )

    def step_raw(self, q, u, refs: np.ndarray, tau_measured, now, memory) -> tuple:
        """One tick on the references vector (`pack_references`' layout: the reference ports'
        vectors concatenated); the core's own tuple (the LeafSystem's path: no `WbcOutput`)."""
        return self.core.step(q, u, refs, tau_measured, now, memory)

    def fallback(self, q, u, message: str, memory) -> tuple[WbcOutput, np.ndarray]:
        """The safe output alone (posture hold + gravity compensation; zero torque without a state)."""
        return _output(self.core.fallback(q, u, message, memory), 0.0, self._nj, self._nv)

    def fallback_raw(self, q, u, message: str, memory) -> tuple:
        return self.core.fallback(q, u, message, memory)

    def payload_wants_update(self, memory, now: float) -> bool:
        return bool(self.core.payload_wants_update(memory, now))


class NativeWholeBodyControlAdapter(NativeWholeBodyControl):
    """Today's stateful interface of `WholeBodyControl` over the pure native tick."""

    def __init__(self, plant, model: RobotModel, config: Wbc):
        super().__init__(plant, model, config)
        self.memory = self.initial_memory()
        self.terms = DynamicsTerms(plant, model, self.mass_scales)  # (hold references for tests)
        self.payload = PayloadView(self) if config.payload.enabled else None
        self._solvers: dict = {}
        self._assemblies: dict = {}
        self.last_terms = None

    def memory_view(self, memory: np.ndarray | None = None) -> dict[str, np.ndarray]:
        return super().memory_view(self.memory if memory is None else memory)

    @property
    def abort_speed_spikes(self) -> int:
        return int(self.memory_view()["abort_speed_spikes"][0])

    def step(self, q, u, refs: WbcReferences, tau_measured=None, now=None) -> WbcOutput:
        out, self.memory = super().step(q, u, refs, tau_measured, now, self.memory)
        return out
