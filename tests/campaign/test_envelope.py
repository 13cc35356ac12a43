"""The campaign's nominal envelope (issue 16, item 3), its YAML, the judge's report of it, the
heat maps and a partial run's report: fast, no full trials."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_load_typed

from alma.campaign.command import ENVELOPE_YAML
from alma.campaign.heatmap import nominal_push_band, success_grid
from alma.campaign.report import summarize, write_report
from alma.campaign.runner import TrialResult
from alma.campaign.trials import Envelope, draw_trial, draw_trials, scenario_facts


def test_the_shipped_envelope_yaml_is_the_default_envelope():
    assert yaml_load_typed(schema=Envelope, filename=str(ENVELOPE_YAML)) == Envelope()


def test_push_margins_are_the_measured_grid_folded_by_symmetry():
    env = Envelope()
    # measured cells: from the front (force at 180°), the right side (90°), the front-right
    assert env.push_margin_ns(180.0, 0.0) == 67.5 and env.push_margin_ns(90.0, 0.5) == 35.0
    assert env.push_margin_ns(135.0, 0.5) == 27.5
    # between two measured phases, the smaller; not trotting, the worst phase
    assert env.push_margin_ns(180.0, 0.4) == 53.8 and env.push_margin_ns(90.0, None) == 35.0
    # linear in the direction between measured ones
    assert env.push_margin_ns(157.5, 0.0) == pytest.approx(0.5 * (67.5 + 53.8))


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 360.0), st.one_of(st.none(), st.floats(0.0, 0.999)))
def test_push_margins_mirror_left_right_and_back_front(deg, phase):
    env = Envelope()
    m = env.push_margin_ns(deg, phase)
    assert m == pytest.approx(env.push_margin_ns(-deg, phase))  # left-right
    assert m == pytest.approx(env.push_margin_ns(180.0 - deg, phase))  # behind as the front
    assert 27.5 <= m <= 68.8
    assert env.push_margin_ns(deg, None) <= m + 1e-12  # the worst phase is the least


def test_the_push_phase_and_the_estimator_are_the_scenarios():
    lead_in, cycle, est = scenario_facts("trot")
    assert cycle == pytest.approx(0.8) and est
    assert scenario_facts("door")[1] is None  # stands first: no trot phase
    for t in draw_trials(3, 8, ["trot", "door"], Envelope()):
        if t.scenario == "trot":
            assert t.push_phase == pytest.approx(((t.push_time_s - lead_in) / cycle) % 1.0)
        else:
            assert t.push_phase is None
        assert t.estimator_in_loop


def test_every_nominal_condition_is_checked():
    env = Envelope()
    t = draw_trial(0, 0, ["trot"], env)
    t.friction, t.payload_kg, t.push_impulse_ns = 0.8, 1.0, 0.0
    assert t.nominal(env)
    for field, bad in (
        ("friction", 0.49),
        ("payload_kg", 2.51),
        ("latency_ticks", 3),
        ("mass_error", 0.11),
        ("estimator_in_loop", False),
    ):
        u = type(t)(**{**asdict(t), field: bad})
        assert not u.nominal(env), field
    limit = t.nominal_push_limit_ns(env)
    assert limit == pytest.approx(0.8 * env.push_margin_ns(t.push_direction_deg, t.push_phase))
    assert type(t)(**{**asdict(t), "push_impulse_ns": limit}).nominal(env)
    assert not type(t)(**{**asdict(t), "push_impulse_ns": limit + 1e-6}).nominal(env)


def test_the_success_grid_counts_each_trial_once():
    p_edges, i_edges = np.linspace(0, 5, 6), np.linspace(0, 60, 7)
    payload = np.array([0.0, 0.5, 4.9, 5.0, 2.5])
    impulse = np.array([0.0, 9.9, 59.0, 60.0, 10.0])
    k, n = success_grid(payload, impulse, np.array([1, 0, 1, 1, 0]), p_edges, i_edges)
    assert n.sum() == 5 and n[0, 0] == 2 and k[0, 0] == 1
    assert n[4, 5] == 2 and k[4, 5] == 2 and n[2, 1] == 1 and k[2, 1] == 0
    assert nominal_push_band(Envelope()) == pytest.approx((0.8 * 27.5, 0.8 * 68.8))


def _results(n=12):
    env = Envelope()
    out = []
    for t in draw_trials(1, n, ["trot", "door"], env):
        fell = t.push_impulse_ns > 40.0
        metrics = {"fell": fell, "arm_yield_ticks": 3 * (t.index % 3), "fallback_ticks": 0}
        out.append(TrialResult(t.to_dict(), not fell, ["fell"] if fell else [], metrics))
    return env, out


def test_the_summary_counts_falls_rungs_and_nominal_rates_per_scenario():
    env, results = _results()
    s = summarize(results, env)
    falls = sum("fell" in r.reasons for r in results)
    assert s["all"]["falls"] == falls
    assert s["nominal"]["falls"] + s["outside_nominal"]["falls"] == falls
    assert s["rungs"]["b: arm yields"] == {
        "ticks": sum(r.metrics["arm_yield_ticks"] for r in results),
        "trials": sum(bool(r.metrics["arm_yield_ticks"]) for r in results),
    }
    assert sum(v["trials"] for v in s["by_scenario_nominal"].values()) == s["nominal"]["trials"]


def test_the_report_draws_a_heat_map_and_a_partial_run_says_so(tmp_path):
    env, results = _results()
    meta = {"seed": 1, "scenarios": ["trot", "door"], "planned_trials": 400}
    write_report(tmp_path, results, env, meta)
    md = (tmp_path / "campaign.md").read_text()
    assert "campaign_heatmap.png" in md and "**Partial run:** 12 of the 400" in md
    assert (tmp_path / "campaign_heatmap.png").stat().st_size > 1000


def test_report_only_rebuilds_the_report_from_the_streamed_results(tmp_path):
    """A stopped campaign keeps its trials (trials.jsonl); `--report-only` reports them, and
    only results of the campaign's own draws count."""
    from alma.cli import main

    env, results = _results(6)
    stray = dict(results[0].trial, friction=0.123)  # (a trial of other draws: left out)
    with (tmp_path / "trials.jsonl").open("w") as f:
        for r in results[:4] + [TrialResult(stray, True)]:
            f.write(json.dumps(asdict(r)) + "\n")
    args = ["campaign", "--scenarios", "trot", "door", "--trials", "6", "--seed", "1"]
    assert main(args + ["--report-only", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "campaign.json").read_text())
    assert [t["trial"]["index"] for t in data["trials"]] == [0, 1, 2, 3]
    assert data["meta"]["planned_trials"] == 6
