"""The Python reference tick with its memory kept in the object: for tests and benchmarks.

`StatefulWholeBodyControl` wraps the pure `wbc.WholeBodyControl.step(q, u, refs, τ_meas, now,
memory) -> (out, memory)` with today's stateful ``step(q, u, refs, tau_measured=None, now=None)``;
`PayloadView` reads the identified payload (m̂, ĉ) from such a wrapper's memory (the compiled
core's adapter uses it too). The LeafSystem keeps the memory in its Context instead.
"""

from __future__ import annotations

import time

import numpy as np

from alma.control.references import WbcReferences
from alma.control.terms import Terms
from alma.control.wbc import WbcOutput, WholeBodyControl
from alma.control.wbc_config import Wbc
from alma.robot.model import RobotModel


class PayloadView:
    """The identified payload in a stateful wrapper's memory (read-only: m̂, ĉ)."""

    def __init__(self, owner):
        self._owner = owner

    @property
    def mass(self) -> float:
        return float(self._owner.memory_view()["payload_mass"][0])

    @property
    def c_G(self) -> np.ndarray:
        return self._owner.memory_view()["payload_c_G"].copy()

    def wants_update(self, now: float) -> bool:
        o = self._owner
        return o.payload_wants_update(o.memory, now)


class StatefulWholeBodyControl(WholeBodyControl):
    """`WholeBodyControl` keeping its memory itself: ``step(q, u, refs, tau_measured=None,
    now=None) -> WbcOutput`` (tests, benchmarks; the LeafSystem keeps the memory in its Context)."""

    def __init__(self, plant, model: RobotModel, config: Wbc):
        super().__init__(plant, model, config)
        self.memory = self.initial_memory()
        self.payload = PayloadView(self) if config.payload.enabled else None

    def memory_view(self, memory: np.ndarray | None = None) -> dict[str, np.ndarray]:
        return super().memory_view(self.memory if memory is None else memory)

    @property
    def abort_speed_spikes(self) -> int:
        return int(self.memory[self.memory_layout["abort_speed_spikes"]][0])

    def step(self, q, u, refs: WbcReferences, tau_measured=None, now=None) -> WbcOutput:
        out, self.memory = super().step(q, u, refs, tau_measured, now, self.memory)
        return out

    def _fallback_now(self, t: Terms | None, message: str) -> WbcOutput:
        """The fallback at the terms `t` (None: no state), this wrapper's memory updated."""
        return self._fallback(t, message, time.perf_counter(), self.memory_view())
