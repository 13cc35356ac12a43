"""The IMU and encoder error models alone (`alma/robot/sensor_models.py`)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RollPitchYaw

from alma.common.so3 import rodrigues
from alma.robot.sensor_models import (
    EncoderSpec,
    ImuSpec,
    encoder_step,
    imu_ideal_from_motion,
    imu_step,
    imu_turn_on_bias,
)

MTI = ImuSpec()
G = np.array([0.0, 0.0, -9.81])


def test_mti_100_figures_as_discrete_sigmas():
    assert MTI.name == "Xsens MTi-100" and MTI.rate_hz >= 400
    # σ_w = N √rate: 0.01 °/s/√Hz → 0.2 °/s at 400 Hz; 60 µg/√Hz → 1.2 mg
    np.testing.assert_allclose(MTI.white_sigma[3:], math.radians(0.2))
    np.testing.assert_allclose(MTI.white_sigma[:3], 1.2e-3 * 9.80665)
    # K = B √(3/τ_c), σ_b = K √Δt
    np.testing.assert_allclose(
        MTI.walk_sigma[3:], math.radians(10 / 3600) * math.sqrt(3 / 1000) * math.sqrt(1 / 400)
    )
    np.testing.assert_allclose(MTI.turn_on_sigma[3:], math.radians(0.5) / 3)
    ideal = MTI.scaled(0.0, 0.0)
    assert (
        not ideal.white_sigma.any() and not ideal.walk_sigma.any() and not ideal.turn_on_sigma.any()
    )


@settings(max_examples=25)
@given(st.integers(0, 2**31 - 1), st.integers(0, 10**6))
def test_imu_samples_depend_on_seed_and_index_only(seed, k):
    b = imu_turn_on_bias(MTI, seed)
    y = np.array([0.1, -0.2, 9.8, 0.01, 0.02, -0.03])
    a, b1 = imu_step(MTI, b, k, y, seed)
    c, b2 = imu_step(MTI, b, k, y, seed)
    assert np.array_equal(a, c) and np.array_equal(b1, b2)
    d, _ = imu_step(MTI, b, k + 1, y, seed)
    assert not np.array_equal(a, d)
    np.testing.assert_array_equal(imu_turn_on_bias(MTI, seed), b)


def test_imu_noise_and_bias_statistics():
    n, seed = 2000, 3
    y = np.zeros(6)
    zero = np.zeros(6)
    white = np.array([imu_step(MTI, zero, k, y, seed)[0] for k in range(n)])
    np.testing.assert_allclose(white.std(axis=0), MTI.white_sigma, rtol=0.05)
    np.testing.assert_allclose(
        white.mean(axis=0), 0.0, atol=4 * MTI.white_sigma.max() / math.sqrt(n)
    )
    biases = np.array([imu_turn_on_bias(MTI, s) for s in range(n)])
    np.testing.assert_allclose(biases.std(axis=0), MTI.turn_on_sigma, rtol=0.05)
    b = zero
    walk = []
    for s in range(150):  # the walk after 64 samples: σ_b √64
        b = zero
        for k in range(64):
            _, b = imu_step(MTI, b, k, y, 1000 + s)
        walk.append(b)
    np.testing.assert_allclose(np.std(walk, axis=0), MTI.walk_sigma * 8, rtol=0.25)


def test_imu_saturates_at_its_full_range():
    m, _ = imu_step(MTI.scaled(0, 0), np.zeros(6), 0, np.array([300.0, -300, 1, 20, -20, 1]), 0)
    np.testing.assert_allclose(
        m, [MTI.accel_range, -MTI.accel_range, 1, MTI.gyro_range, -MTI.gyro_range, 1]
    )


@settings(max_examples=20)
@given(
    st.floats(-3, 3),
    st.floats(-1.5, 1.5),
    st.floats(-3, 3),
    st.lists(st.floats(-2, 2), min_size=6, max_size=6),
)
def test_the_integrated_ideal_sample_is_exact_for_the_strapdown_propagation(r, p, yaw, wv):
    R0 = RollPitchYaw(r, p, yaw).ToRotationMatrix().matrix()
    w, dv = np.array(wv[:3]), np.array(wv[3:])
    dt = 0.0025
    R1 = R0 @ rodrigues(w * dt)
    v0 = np.array([0.3, -0.1, 0.2])
    v1 = v0 + dv * dt
    y = imu_ideal_from_motion(R0, R1, v0, v1, dt, G)
    np.testing.assert_allclose(y[3:], w, atol=1e-9)
    np.testing.assert_allclose(v0 + (R0 @ y[:3] + G) * dt, v1, atol=1e-12)
    # at rest: +g up in the sensor frame; in free fall: 0
    np.testing.assert_allclose(
        imu_ideal_from_motion(R0, R0, v0, v0, dt, G)[:3], R0.T @ -G, atol=1e-12
    )
    np.testing.assert_allclose(
        imu_ideal_from_motion(R0, R0, v0, v0 + G * dt, dt, G)[:3], 0.0, atol=1e-12
    )


@settings(max_examples=25)
@given(st.lists(st.floats(-3.1, 3.1), min_size=18, max_size=18), st.integers(0, 10**6))
def test_encoders_quantise_to_their_resolution(q, k):
    spec = EncoderSpec()
    q = np.array(q)
    q_meas, qd_meas = encoder_step(spec, q, np.zeros(18), k, 5)
    steps = q_meas / spec.resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(q_meas - q).max() <= spec.resolution / 2 + 1e-12
    assert abs(spec.resolution - 2 * math.pi / 2**17) < 1e-15
    assert np.abs(qd_meas).max() < 6 * spec.velocity_noise
