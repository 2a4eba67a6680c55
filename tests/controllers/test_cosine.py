import math

import numpy as np
import pytest

from controllers.cosine import (
    PAPER_HIP_KNEE_RATIO,
    PAPER_PERIOD,
    cosine_hip_knee,
    cosine_offset,
    cosine_offset_acceleration,
    cosine_offset_velocity,
    cosine_peak_acceleration,
    cosine_peak_velocity,
)
from models.errors import InvalidValueError

T = PAPER_PERIOD
A = 0.25


def test_paper_constants():
    assert PAPER_PERIOD == 0.6
    assert PAPER_HIP_KNEE_RATIO == 2.0


def test_peak_is_twice_the_amplitude_at_half_period():
    t = np.linspace(0.0, T, 6001)
    c = cosine_offset(t, A)
    assert cosine_offset(T / 2, A) == pytest.approx(2 * A, abs=1e-15)
    assert c.max() == pytest.approx(2 * A, abs=1e-15)
    assert t[np.argmax(c)] == pytest.approx(T / 2, abs=1e-12)
    assert c.min() >= 0.0


def test_zero_value_and_velocity_at_both_ends_and_outside():
    for t in (0.0, T):
        assert cosine_offset(t, A) == pytest.approx(0.0, abs=1e-15)
        assert cosine_offset_velocity(t, A) == pytest.approx(0.0, abs=1e-13)
    outside = np.array([-1.0, -1e-9, T + 1e-9, 5.0])
    assert np.all(cosine_offset(outside, A) == 0.0)
    assert np.all(cosine_offset_velocity(outside, A) == 0.0)
    assert np.all(cosine_offset_acceleration(outside, A) == 0.0)


def test_acceleration_jumps_at_the_window_edges():
    # Documented discontinuity: 0 just outside, A (2 pi / T)^2 on the closed window's edge.
    jump = A * (2 * math.pi / T) ** 2
    assert cosine_offset_acceleration(0.0, A) == pytest.approx(jump)
    assert cosine_offset_acceleration(-1e-12, A) == 0.0
    assert cosine_offset_acceleration(T, A) == pytest.approx(jump)


def test_vectorised_shapes():
    t = np.linspace(-0.1, 0.7, 12).reshape(3, 4)
    for f in (cosine_offset, cosine_offset_velocity, cosine_offset_acceleration):
        assert f(t, A).shape == (3, 4)
        assert f(0.1, A).shape == ()
    hk = cosine_hip_knee(t, A)
    assert hk.hip.shape == hk.knee.shape == (3, 4)


@pytest.mark.parametrize("period", [0.6, 0.35, 1.3])
def test_analytic_derivatives_match_finite_differences(period):
    # Interior points only: the acceleration is discontinuous at the window's edges.
    t = np.linspace(0.01, period - 0.01, 97)
    h = 1e-6
    fd_vel = (cosine_offset(t + h, A, period) - cosine_offset(t - h, A, period)) / (2 * h)
    fd_acc = (
        cosine_offset_velocity(t + h, A, period) - cosine_offset_velocity(t - h, A, period)
    ) / (2 * h)
    np.testing.assert_allclose(cosine_offset_velocity(t, A, period), fd_vel, atol=1e-7)
    np.testing.assert_allclose(cosine_offset_acceleration(t, A, period), fd_acc, atol=1e-5)


def test_peak_velocity_and_acceleration():
    t = np.linspace(0.0, T, 60001)
    vel = cosine_offset_velocity(t, A)
    assert np.abs(vel).max() == pytest.approx(cosine_peak_velocity(A), rel=1e-8)
    assert t[np.argmax(vel)] == pytest.approx(T / 4, abs=1e-4)
    acc = cosine_offset_acceleration(t, A)
    assert np.abs(acc).max() == pytest.approx(cosine_peak_acceleration(A), rel=1e-12)
    assert cosine_peak_velocity(A) == pytest.approx(A * 2 * math.pi / T)


def test_hip_knee_ratio_and_signs():
    t = np.linspace(-0.1, 0.7, 81)
    base = cosine_offset(t, A)
    for hip_sign in (1, -1):
        for knee_sign in (1, -1):
            hk = cosine_hip_knee(t, A, hip_sign=hip_sign, knee_sign=knee_sign)
            np.testing.assert_allclose(hk.hip, hip_sign * base, atol=0)
            np.testing.assert_allclose(hk.knee, knee_sign * 2.0 * base, atol=1e-16)
    default = cosine_hip_knee(t, A)
    assert default.hip.max() == pytest.approx(2 * A)  # hip +, knee - by default
    assert default.knee.min() == pytest.approx(-4 * A)
    inside = base > 0
    np.testing.assert_allclose(default.knee[inside] / default.hip[inside], -2.0)
    custom = cosine_hip_knee(t, A, ratio=1.5)
    np.testing.assert_allclose(custom.knee, -1.5 * base)


@pytest.mark.parametrize("derivative", [0, 1, 2])
def test_hip_knee_derivatives(derivative):
    t = np.linspace(0.0, T, 31)
    f = (cosine_offset, cosine_offset_velocity, cosine_offset_acceleration)[derivative]
    hk = cosine_hip_knee(t, A, hip_sign=-1, knee_sign=1, derivative=derivative)
    np.testing.assert_allclose(hk.hip, -f(t, A))
    np.testing.assert_allclose(hk.knee, 2.0 * f(t, A))


def test_paper_knee_speed_exceeds_a_2_rad_per_s_knee():
    # Hip amplitude 0.25 -> knee amplitude 0.5 (peak 1.0 rad): 5.2 rad/s at T = 0.6 s.
    t = np.linspace(0.0, T, 601)
    knee_speed = np.abs(cosine_hip_knee(t, 0.25, derivative=1).knee)
    assert knee_speed.max() == pytest.approx(0.5 * 2 * math.pi / 0.6, rel=1e-5)
    assert knee_speed.max() > 2.5 * 2.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"period": 0.0}, "period"),
        ({"period": -0.6}, "period"),
        ({"period": math.inf}, "period"),
        ({"hip_sign": 0}, "hip_sign"),
        ({"knee_sign": 2}, "knee_sign"),
        ({"amplitude": -0.1}, "amplitude"),
        ({"amplitude": math.nan}, "amplitude"),
        ({"ratio": 0.0}, "ratio"),
        ({"derivative": 3}, "derivative"),
    ],
)
def test_invalid_arguments_raise_typed_errors(kwargs, field):
    args = {"t": 0.1, "amplitude": A, **kwargs}
    with pytest.raises(InvalidValueError) as info:
        cosine_hip_knee(**args)
    assert info.value.field == field


def test_nan_time_raises():
    with pytest.raises(InvalidValueError) as info:
        cosine_offset(np.array([0.1, math.nan]), A)
    assert info.value.field == "t"
