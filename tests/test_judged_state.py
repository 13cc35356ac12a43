"""Every criterion is judged on the simulated truth, and the estimate's error is reported apart:
a gripper held still under the campaign envelope's largest sensing noise."""

from __future__ import annotations

from alma.campaign.apply import trial_scenario
from alma.campaign.runner import judge
from alma.campaign.trials import Envelope, Trial
from alma.estimation.estimation_config import TrueState
from alma.metrics.manipulation import gripper_hold_metrics
from alma.run import RunOptions, run


def largest_noise_trial(scenario: str) -> Trial:
    """A campaign trial at the envelope's largest sensing noise, latency and model error; no
    payload, no push, μ = 1."""
    env = Envelope()
    return Trial(
        campaign_seed=0,
        index=0,
        scenario=scenario,
        friction=1.0,
        payload_kg=0.0,
        push_direction_deg=0.0,
        push_impulse_ns=0.0,
        push_duration_s=0.1,
        push_time_s=0.0,
        base_angle_noise=env.base_angle_noise.hi,
        velocity_noise=env.velocity_noise.hi,
        joint_noise=env.joint_noise.hi,
        torque_noise=env.torque_noise.hi,
        base_position_noise=env.base_position_noise.hi,
        latency_ticks=max(env.latency_ticks),
        mass_error=env.mass_error,
        mass_seed=1,
    )


def test_a_held_gripper_under_the_largest_noise_is_judged_on_the_truth():
    """`fixed_gripper_trot` before its trot starts (1.5 s): the gripper held still in I. Measured:
    the estimate is 2.4 cm off the true gripper at worst (`estimate_gripper_position_error_max_m`)
    and reads as a 2.5 cm deviation; the true gripper moves 5.6 mm (the WBC answers the noise: the
    velocity noise alone moves it 4 mm), against 1.2 mm without any perturbation."""
    scenario = trial_scenario(largest_noise_trial("fixed_gripper_trot"), duration=1.5)
    scenario.estimation = TrueState()  # (the `sensing` noise reaches the controllers only so)
    result = run(scenario, RunOptions())
    m = result.metrics
    assert m["metrics_state"] == "true" and judge("fixed_gripper_trot", m) == []
    assert m["gripper_max_deviation_m"] < 0.015
    assert (
        m["estimate_gripper_position_error_max_m"] > 0.01
        and m["estimate_base_position_error_max_m"] > 0.003
    )
    log = result.built.state_log.FindLog(result.simulator.get_context())  # the noisy estimate
    on_estimate = gripper_hold_metrics(log.sample_times(), log.data(), 0.5)[
        "gripper_max_deviation_m"
    ]
    assert on_estimate > 2 * m["gripper_max_deviation_m"]
