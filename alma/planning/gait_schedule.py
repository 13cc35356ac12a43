"""The stateful, event-driven gait schedule over the patterns of `gait.py` (no Drake).

Switching rule (:meth:`GaitSchedule.request_gait`): a switch from the active gait A to the
requested B happens at the first instant, at or after the request, at which **every leg is in
stance** and either (a) A or B is static (``stand``; e.g. trot -> stand at the next 4-leg
support, stand -> trot at once), or (b) A has passed a cycle start (phase 0) strictly after the
request. From that cycle start on A schedules no new lift-offs; legs still airborne land on
schedule and the switch happens at the last touchdown. Among the standard gaits only
``running_trot`` has legs airborne at phase 0 (RF/LH, for 0.1 cycle); all others switch exactly
at A's cycle start. B starts at phase 0 at the switch, from full support. Each leg stays in
stance until B's first lift-off at or after the switch: a leg B has mid-swing at phase 0 skips
that swing, and a leg landing exactly at the switch is not lifted at that same instant. So every
executed swing is a nominal swing of the gait active at its lift-off, and no transition support
is weaker than A's or B's. Requesting the active gait cancels a pending switch (A's lift-offs
resume); a new request replaces a pending one (keeping an already reached cycle start).

Lead-in (``request_gait(B, lead_in=s)``): B's phase 0 is put ``s`` seconds after the switch, so
the robot first stands on all legs for ``s`` seconds (no lift-off before B's phase 0). A planner
looking ahead sees B's first supports coming and can build up the motion B needs from a standing
start (the lateral sway of a pace, the push-off of a pronk) instead of being thrown into B's
first swing with the COM at rest.

Early touchdown (:meth:`GaitSchedule.report_touchdown`) ends the current swing; the leg stays in
stance until its next scheduled lift-off. Late touchdown is not modelled.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

from alma.planning.append_log import AppendLog, clone
from alma.planning.gait import TIME_TOL, Gait, _wrap, support_type


@dataclass(frozen=True)
class SupportPhase:
    """A time interval [t_start, t_end) with a constant set of stance legs."""

    t_start: float
    t_end: float
    stance_legs: tuple[str, ...]

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    @property
    def polygon(self) -> str:
        """'none', 'point', 'line', 'triangle', 'quadrilateral' (or 'polygon' for > 4)."""
        return support_type(len(self.stance_legs))


@dataclass(frozen=True)
class ContactEvent:
    time: float
    leg: str
    kind: str  # "liftoff" | "touchdown"
    early: bool = False  # touchdown reported through report_touchdown


@dataclass(frozen=True)
class SwitchEvent:
    time: float
    from_gait: str
    to_gait: str
    requested_at: float


@dataclass
class _Leg:
    stance: bool
    t_last: float  # last lift-off / touchdown (-inf if unknown)
    t_next: float  # next scheduled event (inf if none)


class GaitSchedule:
    """Stateful gait schedule advanced by time; see the module docstring for the rules."""

    def __init__(self, gait: Gait, t_start: float = 0.0):
        self._gait, self._legs = gait, gait.legs
        self._t0 = float(t_start)  # cycle origin of the active gait (phase 0)
        self._t = float(t_start)
        self._pending: Gait | None = None
        self._pending_lead_in = 0.0
        self._requested_at = math.nan
        self._armed = False  # A reached its cycle start while a switch is pending
        self._rec: list | None = None  # (time, stance tuple) recorder used for prediction
        self._events: list[ContactEvent] | None = None
        self.switch_log: AppendLog = AppendLog()  # SwitchEvents (O(1) copies)
        # horizon -> `_predict`'s result for the current state; a new dict at every change
        # (`_changed`), so copies that share one agree on the state it was computed from.
        self._memo: dict = {}
        self._leg: dict[str, _Leg] = {}
        for leg in gait.legs:  # nominal state at phase 0, from the last lift-off <= t_start
            t_lo = self._next_liftoff(leg, self._t, strict=True) - gait.cycle_time
            t_td = t_lo + gait.swing_duration(leg)
            self._leg[leg] = (
                _Leg(True, -math.inf, math.inf)
                if gait.duty(leg) >= 1.0
                else _Leg(False, t_lo, t_td)
                if self._t < t_td - TIME_TOL
                else _Leg(True, t_td, t_lo + gait.cycle_time)
            )

    def __deepcopy__(self, memo):
        """The per-leg state and the log copied; the gaits and the prediction memo shared."""
        new = clone(self)
        new._leg = {leg: _Leg(s.stance, s.t_last, s.t_next) for leg, s in self._leg.items()}
        new.switch_log = copy.copy(self.switch_log)
        new._rec = None if self._rec is None else list(self._rec)
        new._events = None if self._events is None else list(self._events)
        return new

    def _changed(self) -> None:
        self._memo = {}

    time = property(lambda self: self._t, doc="Current time [s].")
    legs = property(lambda self: self._legs, doc="Leg names (order of the initial gait).")
    gait = property(lambda self: self._gait, doc="The active gait.")
    pending_gait = property(lambda self: self._pending, doc="Requested, not yet active gait.")

    cycle_phase = property(
        lambda self: _wrap((self._t - self._t0) / self._gait.cycle_time),
        doc="Phase of the active gait's cycle in [0, 1).",
    )

    def in_stance(self, leg: str) -> bool:
        return self._leg[leg].stance

    def contact_states(self) -> dict[str, bool]:
        """{leg: True if in stance}."""
        return {leg: s.stance for leg, s in self._leg.items()}

    def stance_legs(self) -> tuple[str, ...]:
        return tuple(leg for leg in self.legs if self._leg[leg].stance)

    def phase(self, leg: str) -> float:
        """Progress in [0, 1) of the leg's current stance or swing (0 if unbounded)."""
        s = self._leg[leg]
        if not (math.isfinite(s.t_last) and math.isfinite(s.t_next)):
            return 0.0
        p = (self._t - s.t_last) / max(s.t_next - s.t_last, TIME_TOL)
        return min(max(p, 0.0), math.nextafter(1.0, 0.0))

    def upcoming_events(self, horizon: float) -> list[ContactEvent]:
        """Predicted lift-offs/touchdowns in (now, now + horizon], pending switch included."""
        return list(self._predict(horizon)[1])

    def next_swing(self, leg: str) -> tuple[float, float] | None:
        """(lift-off, touchdown) of the current swing, else of the next predicted one."""
        s = self._leg[leg]
        if not s.stance:
            return (s.t_last, s.t_next)
        evs = [e for e in self._predict(2.0 * self._lookahead())[1] if e.leg == leg]
        for e0, e1 in zip(evs, evs[1:]):
            if e0.kind == "liftoff":
                return (e0.time, e1.time)
        return None

    def swing_duration(self, leg: str) -> float:
        """Duration of the current (or next) swing of ``leg``; 0 if none is scheduled."""
        sw = self.next_swing(leg)
        return 0.0 if sw is None else sw[1] - sw[0]

    def time_to_liftoff(self, leg: str) -> float:
        """Time until the leg's next lift-off (pending switch included; inf if none)."""
        return self._time_to(leg, "liftoff")

    def time_to_touchdown(self, leg: str) -> float:
        """Time until the leg's next touchdown (inf if none)."""
        return self._time_to(leg, "touchdown")

    def support_phases(self, horizon: float) -> list[SupportPhase]:
        """Support phases tiling [now, now + horizon] (consecutive ones differ in stance set)."""
        if horizon <= 0.0:
            raise ValueError("horizon must be > 0")
        t_end = self._t + horizon
        changes = self._predict(horizon)[0]
        out: list[SupportPhase] = []
        start, cur = self._t, self.stance_legs()
        for tau, stance in changes:
            if tau >= t_end - TIME_TOL:
                break
            if stance == cur:
                continue
            if tau - start <= TIME_TOL:  # numerically empty phase: drop it, maybe re-merge
                cur = stance
                if out and out[-1].stance_legs == cur:
                    start = out.pop().t_start
                continue
            out.append(SupportPhase(start, tau, cur))
            start, cur = tau, stance
        out.append(SupportPhase(start, t_end, cur))
        return out

    def request_gait(self, gait: Gait, lead_in: float = 0.0) -> None:
        """Request a switch to ``gait``; it happens at the next safe instant (module doc).

        ``lead_in`` [s] >= 0: full support after the switch before ``gait``'s phase 0.
        """
        self._changed()
        if set(gait.legs) != set(self.legs):
            raise ValueError(f"gait legs {gait.legs} differ from schedule legs {self.legs}")
        if not (math.isfinite(lead_in) and lead_in >= 0.0):
            raise ValueError(f"lead_in must be finite and >= 0, got {lead_in}")
        if gait == self._gait:
            self._pending = None
            if self._armed:  # cancelled while waiting: resume A's lift-offs from now on
                self._armed = False
                self._reschedule_stance(self._t)
                self._liftoffs(self._t)
            return
        self._pending, self._requested_at, self._pending_lead_in = gait, self._t, float(lead_in)
        if self._try_switch(self._t):
            self._liftoffs(self._t)

    def advance_to(self, t: float) -> None:
        """Advance the schedule to absolute time ``t`` (>= current time)."""
        self._changed()
        if t < self._t - TIME_TOL:
            raise ValueError(f"cannot go back in time ({t} < {self._t})")
        t_final = max(self._t, float(t))  # events within TIME_TOL after t are processed too
        while True:
            tau = self._next_event_time()
            if tau > t + TIME_TOL:
                break
            self._t = max(self._t, tau)
            self._touchdowns(tau)
            if (
                self._pending is not None
                and not self._armed
                and self._is_cycle_start(tau)
                and not self._gait.is_static
            ):
                self._arm()
            self._try_switch(tau)
            self._liftoffs(tau)
            if self._rec is not None:
                self._rec.append((tau, self.stance_legs()))
        self._t = t_final

    def advance(self, dt: float) -> None:
        self.advance_to(self._t + dt)

    def report_touchdown(self, leg: str, t: float | None = None) -> bool:
        """Contact feedback: ``leg`` touched down at ``t`` (default: now).

        Ends the swing early: the leg is in stance until its next scheduled lift-off. Returns
        False (and changes nothing) if the leg is not in swing or ``t`` precedes its lift-off.
        A ``t`` in the future first advances the schedule to ``t``.
        """
        self._changed()
        t = self._t if t is None else float(t)
        if t > self._t:
            self.advance_to(t)
        s = self._leg[leg]
        if s.stance or t < s.t_last - TIME_TOL:
            return False
        t_td = max(t, s.t_last)
        nxt = self._next_liftoff(leg, t_td, strict=True)
        if nxt <= self._t + TIME_TOL:
            nxt = self._next_liftoff(leg, self._t, strict=True)
        if self._armed:
            nxt = math.inf
        s.stance, s.t_last, s.t_next = True, t_td, nxt
        self._log(ContactEvent(t_td, leg, "touchdown", early=True))
        if self._try_switch(self._t):
            self._liftoffs(self._t)
        return True

    def _log(self, ev: ContactEvent) -> None:
        if self._events is not None:  # only prediction copies record events
            self._events.append(ev)

    def _next_liftoff(self, leg: str, tau: float, strict: bool) -> float:
        g = self._gait
        if g.duty(leg) >= 1.0:
            return math.inf
        T, o = g.cycle_time, g.liftoff(leg)
        x = (tau - self._t0) / T - o
        k = math.floor(x + TIME_TOL / T) + 1 if strict else math.ceil(x - TIME_TOL / T)
        return self._t0 + (k + o) * T

    def _next_cycle_start(self) -> float:
        T = self._gait.cycle_time
        return self._t0 + (math.floor((self._t - self._t0) / T + TIME_TOL / T) + 1) * T

    def _is_cycle_start(self, tau: float) -> bool:
        x = (tau - self._t0) / self._gait.cycle_time
        return abs(x - round(x)) * self._gait.cycle_time <= TIME_TOL

    def _next_event_time(self) -> float:
        tau = min(s.t_next for s in self._leg.values())
        if self._pending is not None and not self._armed and not self._gait.is_static:
            tau = min(tau, self._next_cycle_start())
        return tau

    def _touchdowns(self, tau: float) -> None:
        for leg, s in self._leg.items():
            if not s.stance and s.t_next <= tau + TIME_TOL:
                t_td = s.t_next
                s.stance, s.t_last = True, t_td
                s.t_next = math.inf if self._armed else self._next_liftoff(leg, t_td, strict=True)
                self._log(ContactEvent(t_td, leg, "touchdown"))

    def _liftoffs(self, tau: float) -> None:
        for leg, s in self._leg.items():
            if s.stance and s.t_next <= tau + TIME_TOL:
                t_lo = s.t_next
                s.stance, s.t_last = False, t_lo
                s.t_next = t_lo + self._gait.swing_duration(leg)
                self._log(ContactEvent(t_lo, leg, "liftoff"))

    def _arm(self) -> None:
        """A reached its cycle start with a switch pending: no more lift-offs under A."""
        self._armed = True
        for s in self._leg.values():
            if s.stance:
                s.t_next = math.inf

    def _try_switch(self, tau: float) -> bool:
        b = self._pending
        if b is None or not all(s.stance for s in self._leg.values()):
            return False
        a = self._gait
        if not (a.is_static or b.is_static or self._armed):
            return False
        self.switch_log.append(SwitchEvent(tau, a.name, b.name, self._requested_at))
        self._gait, self._t0, self._pending, self._armed = (
            b,
            tau + self._pending_lead_in,
            None,
            False,
        )
        self._reschedule_stance(tau)
        for s in self._leg.values():
            if not math.isfinite(s.t_last):  # unbounded stance (stand): phase from here
                s.t_last = tau
        return True

    def _reschedule_stance(self, tau: float) -> None:
        """Stance legs wait for the active gait's first lift-off >= tau (> tau if just landed),
        and not before its phase 0 (a lead-in puts the cycle origin after tau)."""
        start = max(tau, self._t0)
        for leg, s in self._leg.items():
            if s.stance:
                just_landed = abs(s.t_last - tau) <= TIME_TOL and start - tau <= TIME_TOL
                s.t_next = self._next_liftoff(leg, start, strict=just_landed)

    def _lookahead(self) -> float:  # covers switch wait + one cycle of the next gait
        return 3.0 * self._gait.cycle_time + 2.0 * getattr(self._pending, "cycle_time", 0.0)

    def _predict(self, horizon: float) -> tuple[tuple, tuple]:
        """(stance changes, contact events) of the next `horizon` s, memoized per state."""
        hit = self._memo.get(horizon)
        if hit is not None:
            return hit
        sim = clone(self)
        sim._leg = {leg: _Leg(s.stance, s.t_last, s.t_next) for leg, s in self._leg.items()}
        sim.switch_log = AppendLog()  # (a prediction's switches are not the run's)
        sim._rec, sim._events = [], []
        sim.advance_to(self._t + horizon)
        out = self._memo[horizon] = (tuple(sim._rec), tuple(sim._events))
        return out

    def _time_to(self, leg: str, kind: str) -> float:
        for ev in self._predict(self._lookahead())[1]:
            if ev.leg == leg and ev.kind == kind:
                return ev.time - self._t
        return math.inf
