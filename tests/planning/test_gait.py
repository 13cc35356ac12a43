"""Tests for alma.planning.gait."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alma.planning.gait import DEFAULT_GAIT_PARAMETERS, Gait, standard_gaits, support_type
from alma.planning.gait_schedule import GaitSchedule

GAITS = standard_gaits()
LEGS = ("LF", "RF", "LH", "RH")
NAMES = sorted(GAITS)
DYNAMIC = [n for n in NAMES if n != "stand"]
EPS = 1e-9
times = st.floats(0.0, 5.0, allow_nan=False)


def started(name, t_start=0.0, gaits=GAITS):
    """A schedule that stands at t_start and immediately switches to ``name``."""
    sch = GaitSchedule(gaits["stand"], t_start)
    sch.request_gait(gaits[name])
    return sch


def nominal(name, t_start=0.0, gaits=GAITS):
    """A schedule created directly in ``name`` at phase 0 (no start-up transition)."""
    return GaitSchedule(gaits[name], t_start)


def stance_at(phases, t):
    for ph in phases:
        if ph.t_start - EPS <= t < ph.t_end - EPS:
            return set(ph.stance_legs)
    raise AssertionError(f"{t} not covered")


def check_tiling(phases, t0, t1):
    assert phases[0].t_start == pytest.approx(t0, abs=EPS)
    assert phases[-1].t_end == pytest.approx(t1, abs=EPS)
    for a, b in zip(phases[:-1], phases[1:]):
        assert a.t_end == b.t_start  # no gaps, no overlaps
        assert a.stance_legs != b.stance_legs  # merged
    assert all(ph.duration > EPS for ph in phases)


def stance_time(phases, leg):
    return sum(ph.duration for ph in phases if leg in ph.stance_legs)


# ------------------------------------------------------------------ gait definitions
def test_standard_gait_parameters():
    for name, g in GAITS.items():
        assert g.legs == LEGS
        assert (g.cycle_time, g.duty_factor[0]) == DEFAULT_GAIT_PARAMETERS[name]
    assert GAITS["stand"].is_static
    assert GAITS["static_walk"].min_stance_legs() == 3
    assert GAITS["trot"].min_stance_legs() == 2 and GAITS["pace"].min_stance_legs() == 2
    for name in ("running_trot", "pronk"):
        assert GAITS[name].has_flight_phase()
    for name in ("stand", "static_walk", "trot", "pace"):
        assert not GAITS[name].has_flight_phase()
    # crawl order LH -> LF -> RH -> RF
    sw = GAITS["static_walk"]
    assert sorted(LEGS, key=sw.liftoff) == ["LH", "LF", "RH", "RF"]


def test_overrides_and_custom_leg_names():
    g = standard_gaits(("a", "b", "c", "d"), cycle_time={"trot": 1.0}, duty_factor={"trot": 0.55})
    trot = g["trot"]
    assert trot.cycle_time == 1.0 and trot.duty("a") == 0.55
    assert trot.liftoff("a") == trot.liftoff("d") != trot.liftoff("b")  # LF+RH diagonal
    assert g["pace"].liftoff("a") == g["pace"].liftoff("c")  # LF+LH lateral
    with pytest.raises(ValueError):
        standard_gaits(cycle_time={"gallop": 1.0})
    with pytest.raises(ValueError):
        standard_gaits(("a", "b", "c"))


def test_gait_validation():
    with pytest.raises(ValueError):
        Gait("x", 1.0, ("a", "a"), (0, 0), (0.5, 0.5))
    with pytest.raises(ValueError):
        Gait("x", 0.0, ("a",), (0,), (0.5,))
    with pytest.raises(ValueError):
        Gait("x", 1.0, ("a",), (0,), (0.0,))
    with pytest.raises(ValueError):
        Gait("x", 1.0, ("a", "b"), (0,), (0.5, 0.5))
    g = Gait("x", 1.0, ("a",), (-0.25,), (0.5,))
    assert g.liftoff("a") == 0.75 and g.touchdown("a") == 0.25
    assert Gait.from_touchdown("x", 1.0, ("a",), (0.25,), (0.5,)) == g
    sch = GaitSchedule(GAITS["stand"])
    with pytest.raises(ValueError):
        sch.request_gait(g)
    sch.advance_to(1.0)
    with pytest.raises(ValueError):
        sch.advance_to(0.5)


def test_support_type_names():
    assert [support_type(n) for n in range(6)] == [
        "none",
        "point",
        "line",
        "triangle",
        "quadrilateral",
        "polygon",
    ]


# ------------------------------------------------------------------ nominal schedule
@settings(max_examples=60, deadline=None)
@given(st.sampled_from(NAMES), times, st.floats(0.3, 6.0))
def test_horizon_phases_tile_the_horizon(name, t_adv, horizon):
    sch = started(name)
    sch.advance_to(t_adv)
    phases = sch.support_phases(horizon)
    check_tiling(phases, t_adv, t_adv + horizon)
    assert set(phases[0].stance_legs) == {l for l in LEGS if sch.in_stance(l)}
    for ph in phases:
        assert ph.polygon == support_type(len(ph.stance_legs))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(NAMES), st.floats(0.3, 2.5), st.floats(0.3, 0.95), times)
def test_measured_duty_factor_equals_configured(name, T, duty, t_adv):
    if name == "stand":
        duty = 1.0
    gaits = standard_gaits(cycle_time={name: T}, duty_factor={name: duty})
    sch = nominal(name, gaits=gaits)
    sch.advance_to(t_adv)  # any window of one cycle length
    phases = sch.support_phases(T)
    for leg in LEGS:
        assert stance_time(phases, leg) / T == pytest.approx(duty, abs=5e-9)


@pytest.mark.parametrize("name", DYNAMIC)
def test_schedule_is_periodic_and_matches_gait(name):
    g = GAITS[name]
    sch = nominal(name, t_start=0.3)
    phases = sch.support_phases(4 * g.cycle_time)
    for i in range(200):
        t = 0.3 + i * g.cycle_time / 200 + 1e-4
        s = stance_at(phases, t)
        assert s == stance_at(phases, t + g.cycle_time) == stance_at(phases, t + 2 * g.cycle_time)
        assert s == set(g.stance_legs(((t - 0.3) / g.cycle_time) % 1.0))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 0.5), min_size=1, max_size=30))
def test_trot_diagonals_and_pace_laterals_share_contact(steps):
    trot, pace = started("trot"), started("pace")
    for dt in steps:
        trot.advance(dt)
        pace.advance(dt)
        assert trot.in_stance("LF") == trot.in_stance("RH")
        assert trot.in_stance("RF") == trot.in_stance("LH")
        assert trot.in_stance("LF") or trot.in_stance("RF")
        assert pace.in_stance("LF") == pace.in_stance("LH")
        assert pace.in_stance("RF") == pace.in_stance("RH")
        assert 0.0 <= trot.phase("LF") < 1.0


@pytest.mark.parametrize("name", NAMES)
def test_flight_phases_and_static_walk_support(name):
    phases = nominal(name).support_phases(3 * GAITS[name].cycle_time)
    kinds = {ph.polygon for ph in phases}
    assert ("none" in kinds) == (name in ("running_trot", "pronk"))
    if name == "static_walk":
        assert min(len(ph.stance_legs) for ph in phases) >= 3
        assert kinds == {"triangle", "quadrilateral"}
    if name in ("trot", "pace"):
        assert kinds == {"line", "quadrilateral"}
    if name == "stand":
        assert len(phases) == 1 and phases[0].polygon == "quadrilateral"


def test_timing_queries_in_trot():
    sch = started("trot")  # LF/RH swing [0, 0.32), RF/LH swing [0.4, 0.72)
    sch.advance_to(0.16)
    assert sch.phase("LF") == pytest.approx(0.5)
    assert sch.time_to_touchdown("LF") == pytest.approx(0.16)
    assert sch.time_to_liftoff("LF") == pytest.approx(0.64)
    assert sch.time_to_liftoff("RF") == pytest.approx(0.24)
    assert sch.swing_duration("LF") == pytest.approx(0.32)
    assert sch.next_swing("RF") == pytest.approx((0.4, 0.72))
    assert sch.phase("RF") == pytest.approx(0.16 / 0.4)  # stance counted from the switch
    nom = nominal("trot")
    nom.advance_to(0.16)
    assert nom.phase("RF") == pytest.approx((0.16 + 0.08) / 0.48)  # stance since -0.08
    assert nom.next_swing("LF") == pytest.approx((0.0, 0.32))
    assert math.isinf(GaitSchedule(GAITS["stand"]).time_to_liftoff("LF"))
    assert GaitSchedule(GAITS["stand"]).swing_duration("LF") == 0.0


# ------------------------------------------------------------------ early touchdown
@settings(max_examples=50, deadline=None)
@given(st.floats(0.01, 0.31))
def test_early_touchdown_ends_swing(t_td):
    sch = started("trot")
    sch.advance_to(t_td)
    assert not sch.in_stance("LF")
    assert sch.report_touchdown("LF")
    assert sch.in_stance("LF") and not sch.in_stance("RH")
    assert not sch.report_touchdown("LF")  # already in stance
    assert sch.time_to_liftoff("LF") == pytest.approx(0.8 - t_td)  # next scheduled lift-off
    phases = sch.support_phases(1.2)
    check_tiling(phases, t_td, t_td + 1.2)
    assert all("LF" in ph.stance_legs for ph in phases if ph.t_end <= 0.8 + EPS)
    assert stance_at(phases, 0.2 if t_td < 0.2 else 0.31) == {"LF", "RF", "LH"}
    assert stance_at(phases, 0.85) == {"RF", "LH"}  # back on schedule
    sch.advance_to(0.9)
    assert sch.swing_duration("LF") == pytest.approx(0.32)


def test_touchdown_reports_at_other_times():
    sch = started("trot")
    assert sch.report_touchdown("LF", 0.1)  # future time: advances first
    assert sch.time == pytest.approx(0.1) and sch.in_stance("LF")
    sch.advance_to(0.5)  # RF/LH swing since 0.4
    assert not sch.report_touchdown("RF", 0.3)  # before its lift-off: ignored
    assert sch.report_touchdown("RF", 0.45)  # detected late: recorded at 0.45
    assert sch.in_stance("RF") and sch.phase("RF") > 0.0


def test_early_touchdown_lets_pending_stand_switch_happen():
    sch = started("trot")
    sch.advance_to(0.1)
    sch.request_gait(GAITS["stand"])
    assert sch.gait.name == "trot" and sch.pending_gait.name == "stand"
    sch.report_touchdown("LF", 0.2)
    assert sch.gait.name == "trot"
    sch.report_touchdown("RH", 0.2)
    assert sch.gait.name == "stand" and sch.switch_log[-1].time == pytest.approx(0.2)
    assert all(sch.contact_states().values())


# ------------------------------------------------------------------ switching
def test_stand_trot_stand_switch_times():
    sch = GaitSchedule(GAITS["stand"])
    sch.advance_to(0.37)
    sch.request_gait(GAITS["trot"])  # stand: switch at once
    assert sch.gait.name == "trot" and sch.switch_log[-1].time == pytest.approx(0.37)
    assert sch.stance_legs() == ("RF", "LH")
    sch.advance_to(0.37 + 0.1)
    sch.request_gait(GAITS["stand"])  # first all-stance instant: LF/RH touchdown
    sch.advance_to(2.0)
    assert sch.switch_log[-1].time == pytest.approx(0.37 + 0.32)
    assert sch.switch_log[-1].requested_at == pytest.approx(0.47)
    sch.request_gait(GAITS["stand"])  # no-op
    assert sch.pending_gait is None


def test_request_exactly_at_cycle_start_waits_for_the_next_one():
    sch = nominal("trot")
    sch.advance_to(0.8)  # LF/RH have just lifted off under trot
    sch.request_gait(GAITS["pace"])
    sch.advance_to(1.59)
    assert sch.gait.name == "trot"
    sch.advance_to(1.6)
    assert sch.gait.name == "pace" and sch.switch_log[-1].time == pytest.approx(1.6)
    assert sch.stance_legs() == ("RF", "RH")


def test_pending_request_can_be_replaced_or_cancelled():
    sch = started("trot")
    sch.advance_to(0.1)
    sch.request_gait(GAITS["pace"])
    sch.request_gait(GAITS["trot"])  # cancels
    sch.advance_to(3.0)
    assert [e.to_gait for e in sch.switch_log] == ["trot"]


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(NAMES), st.sampled_from(NAMES), st.floats(0.0, 3.0))
def test_switching_rule_and_safety(a_name, b_name, t_req):
    a, b = GAITS[a_name], GAITS[b_name]
    sch = started(a_name)  # A's cycle origin is t = 0
    sch.advance_to(t_req)
    before = sch.support_phases(2 * a.cycle_time)  # what A alone would do
    in_swing_at_req = not all(sch.contact_states().values())
    sch.request_gait(b)
    horizon = 2 * a.cycle_time + 3 * b.cycle_time
    predicted = sch.support_phases(horizon)
    events = sch.upcoming_events(horizon)
    t = t_req
    while t < t_req + horizon - 0.02:  # stepping reproduces the prediction
        t += 0.013
        sch.advance_to(t)
        if min(abs(t - ph.t_start) for ph in predicted) > 1e-7:
            assert set(sch.stance_legs()) == stance_at(predicted, t)
    if a_name == b_name:
        assert len(sch.switch_log) == (a_name != "stand")
        return
    sw = sch.switch_log[-1]
    assert (sw.from_gait, sw.to_gait) == (a_name, b_name) and sw.requested_at == t_req
    t_s = sw.time
    assert t_s >= t_req - EPS
    # --- the switch happens at the documented safe instant, and at the first one
    next_cycle = (math.floor(t_req / a.cycle_time + 1e-9) + 1) * a.cycle_time
    # legs airborne at A's cycle start land on schedule; then the switch (full support)
    landing = [
        next_cycle + a.touchdown(l) * a.cycle_time for l in LEGS if not a.in_stance(l, 1.0 - 1e-9)
    ]
    armed_switch = max([next_cycle] + landing)
    all_stance = [max(ph.t_start, t_req) for ph in before if len(ph.stance_legs) == 4]
    if a.is_static:
        assert t_s == pytest.approx(t_req)
    elif b.is_static:
        first = min(all_stance + [armed_switch]) if in_swing_at_req else t_req
        assert t_s == pytest.approx(first, abs=1e-9)
    else:
        assert t_s == pytest.approx(armed_switch, abs=1e-9)
    # B starts from full support: legs not in stance right after t_s lift off exactly at t_s
    if t_req + 1e-9 < t_s < t_req + horizon - 1e-6:  # (immediate: lift-offs precede events)
        lifted = {ev.leg for ev in events if ev.kind == "liftoff" and abs(ev.time - t_s) < 1e-9}
        assert stance_at(predicted, t_s) | lifted == set(LEGS)
    if a_name != "running_trot":
        assert t_s == pytest.approx(next_cycle) or a.is_static or b.is_static
    check_tiling(predicted, t_req, t_req + horizon)
    # --- support never weaker than both gaits allow
    floor = min(a.min_stance_legs(), b.min_stance_legs())
    assert all(len(ph.stance_legs) >= floor for ph in predicted)
    # --- no leg jumps into mid-swing: every complete swing is a nominal A or B swing
    open_lo = {}
    for ev in events:
        if ev.kind == "liftoff":
            open_lo[ev.leg] = ev.time
        elif ev.leg in open_lo:
            dur = ev.time - open_lo.pop(ev.leg)
            assert (
                min(abs(dur - a.swing_duration(ev.leg)), abs(dur - b.swing_duration(ev.leg))) < 1e-9
            )
    # --- after the transition the schedule is exactly B, phase 0 at the switch
    settle = t_s + a.cycle_time + b.cycle_time
    for ph in predicted:
        if ph.t_start >= settle:
            tm = 0.5 * (ph.t_start + ph.t_end)
            assert set(ph.stance_legs) == set(b.stance_legs(((tm - t_s) / b.cycle_time) % 1))


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(NAMES),
    st.sampled_from(NAMES),
    st.floats(0.0, 2.0),
    st.lists(st.floats(0.001, 0.2), min_size=5, max_size=40),
)
def test_prediction_matches_stepping(a_name, b_name, t_req, steps):
    sch = started(a_name)
    sch.advance_to(t_req)
    sch.request_gait(GAITS[b_name])
    horizon = sum(steps) + 0.01
    predicted = sch.support_phases(horizon)
    t = t_req
    for dt in steps:
        t += dt
        sch.advance_to(t)
        if min(abs(t - ph.t_start) for ph in predicted) > 1e-7:
            assert set(sch.stance_legs()) == stance_at(predicted, t)


@pytest.mark.parametrize("target", ["stand", "trot", "pace", "static_walk"])
def test_running_trot_exit_waits_for_airborne_pair(target):
    sch = nominal("running_trot")  # RF/LH airborne at each cycle start until 0.1 T
    sch.advance_to(0.2)
    sch.request_gait(GAITS[target])
    phases = sch.support_phases(1.5)
    assert sch.time_to_touchdown("RF") == pytest.approx(0.46)
    sch.advance_to(0.62)
    assert sch.gait.name == "running_trot"
    assert sch.stance_legs() == ("LF", "RH")  # A's lift-offs at 0.6 are suppressed
    sch.advance_to(1.0)
    assert sch.switch_log[-1].time == pytest.approx(0.66)  # RF/LH touchdown
    assert stance_at(phases, 0.62) == {"LF", "RH"}
    b = GAITS[target]  # B lifts its phase-0 legs, except those that just landed (RF/LH)
    lifted = {l for l in LEGS if b.duty(l) < 1 and b.liftoff(l) == 0.0} - {"RF", "LH"}
    assert stance_at(phases, 0.66) == set(LEGS) - lifted
    sch2 = nominal("running_trot")  # cancelling while waiting resumes A
    sch2.advance_to(0.61)
    sch2.request_gait(GAITS[target])
    sch2.request_gait(GAITS["running_trot"])
    sch2.advance_to(3.0)
    assert sch2.switch_log == [] and sch2.gait.name == "running_trot"


def test_early_touchdown_while_waiting_for_switch():
    sch = nominal("running_trot")
    sch.advance_to(0.5)
    sch.request_gait(GAITS["trot"])
    sch.advance_to(0.63)  # armed at 0.6, RF/LH still airborne
    assert sch.gait.name == "running_trot"
    sch.report_touchdown("RF")
    assert sch.gait.name == "running_trot"
    sch.report_touchdown("LH")
    assert sch.gait.name == "trot" and sch.switch_log[-1].time == pytest.approx(0.63)
    assert sch.stance_legs() == ("RF", "LH")  # trot lifts LF/RH at its phase 0


def test_any_number_of_legs():
    legs = ("L1", "L2", "L3", "R1", "R2", "R3")
    tripod = Gait.from_mapping(
        "tripod", 1.0, {"L1": 0, "R2": 0, "L3": 0, "R1": 0.5, "L2": 0.5, "R3": 0.5}, 0.6
    )
    stand = Gait("stand", 1.0, legs, (0,) * 6, (1.0,) * 6)
    sch = GaitSchedule(stand)
    sch.request_gait(tripod)
    phases = sch.support_phases(2.0)
    check_tiling(phases, 0.0, 2.0)
    assert {ph.polygon for ph in phases} == {"triangle", "polygon"}
    assert tripod.min_stance_legs() == 3
