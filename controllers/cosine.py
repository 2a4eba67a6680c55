"""The paper's cosine feedforward instruction, as pure functions of time.

CTBC (Li et al., section "Feedforward Instruction Learning") injects a feedforward trajectory into
the hip-pitch and knee-pitch joints of the leg the contact trigger lifted::

    a_ff(t) = A (1 - cos(2 pi t / T)),    T = 0.6 s,

with hip:knee = 1:2; the paper's trajectory "was originally designed for a 10 cm lift height". It
gives no value for ``A``, so the amplitude is always the caller's choice, read from the robot (a
scratch Tron1-like model rose 0.207 m with amplitudes hip 0.25 rad, knee 0.5 rad; FACTS.md).

Outside ``0 <= t <= T`` the offset is zero. Value and velocity are continuous at both ends; the
acceleration is not: it steps from 0 to ``A (2 pi / T)^2`` at ``t = 0`` and back at ``t = T``.
The peak speed is ``A 2 pi / T`` at ``t = T/4``: with the paper's ``T`` a knee amplitude of 0.5 rad
moves the knee at 5.2 rad/s, well above a 2 rad/s knee (Cowarobot R0), which is why
:mod:`controllers.limit_projection` exists.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.errors import InvalidValueError

PAPER_PERIOD = 0.6
"""Duration ``T`` of the paper's lift [s]: ``T = 0.6 s`` (../shared/paper/ctbc.tex, section
"Feedforward Instruction Learning"). The one declaration of the lift's length: the cosine's
period, the trigger's and the periodic schedule's ``lift_duration`` and an optimized lift's
fixed duration default to it."""

PAPER_HIP_KNEE_RATIO = 2.0
"""Knee amplitude over hip amplitude in the paper (hip:knee = 1:2) [-]."""


class HipKneeOffsets(NamedTuple):
    """Hip-pitch and knee-pitch offsets (or their derivatives), each the shape of ``t``.

    Attributes:
        hip: Hip-pitch offset [rad] (velocity [rad/s], acceleration [rad/s^2]).
        knee: Knee-pitch offset [rad] (velocity [rad/s], acceleration [rad/s^2]).
    """

    hip: NDArray[np.float64]
    knee: NDArray[np.float64]


def cosine_offset(
    t: ArrayLike, amplitude: float, period: float = PAPER_PERIOD
) -> NDArray[np.float64]:
    """The paper's instruction ``A (1 - cos(2 pi t / T))`` for ``0 <= t <= T``, else 0.

    Args:
        t: Time since the trigger fired [s], any shape.
        amplitude: ``A`` [rad]; the peak offset is ``2 A`` at ``t = T/2``. Any sign.
        period: ``T`` [s], > 0; the paper's by default (:data:`PAPER_PERIOD`).

    Returns:
        Offset [rad], the shape of ``t`` (0-d for a scalar ``t``).

    Raises:
        InvalidValueError: A non-positive or non-finite ``period``, a non-finite ``amplitude`` or
            a NaN in ``t``.
    """
    time, omega = _checked(t, amplitude, period)
    inside = (time >= 0.0) & (time <= period)
    return np.where(inside, amplitude * (1.0 - np.cos(omega * time)), 0.0)


def cosine_offset_velocity(
    t: ArrayLike, amplitude: float, period: float = PAPER_PERIOD
) -> NDArray[np.float64]:
    """Time derivative of :func:`cosine_offset`: ``A (2 pi / T) sin(2 pi t / T)`` inside, else 0.

    Args:
        t: Time since the trigger fired [s], any shape.
        amplitude: ``A`` [rad].
        period: ``T`` [s], > 0.

    Returns:
        Velocity [rad/s], the shape of ``t``; zero at ``t = 0`` and ``t = T``, peak
        ``A 2 pi / T`` at ``t = T/4``.

    Raises:
        InvalidValueError: As :func:`cosine_offset`.
    """
    time, omega = _checked(t, amplitude, period)
    inside = (time >= 0.0) & (time <= period)
    return np.where(inside, amplitude * omega * np.sin(omega * time), 0.0)


def cosine_offset_acceleration(
    t: ArrayLike, amplitude: float, period: float = PAPER_PERIOD
) -> NDArray[np.float64]:
    """Second time derivative of :func:`cosine_offset`: ``A (2 pi / T)^2 cos(2 pi t / T)`` inside.

    The acceleration jumps at both ends of the window (``A (2 pi / T)^2`` at ``t = 0`` and
    ``t = T``, where the closed window ``0 <= t <= T`` takes the inside value; 0 outside).

    Args:
        t: Time since the trigger fired [s], any shape.
        amplitude: ``A`` [rad].
        period: ``T`` [s], > 0.

    Returns:
        Acceleration [rad/s^2], the shape of ``t``.

    Raises:
        InvalidValueError: As :func:`cosine_offset`.
    """
    time, omega = _checked(t, amplitude, period)
    inside = (time >= 0.0) & (time <= period)
    return np.where(inside, amplitude * omega**2 * np.cos(omega * time), 0.0)


def cosine_peak_velocity(amplitude: float, period: float = PAPER_PERIOD) -> float:
    """Largest ``|velocity|`` of :func:`cosine_offset`: ``|A| 2 pi / T`` [rad/s].

    Args:
        amplitude: ``A`` [rad].
        period: ``T`` [s], > 0.

    Returns:
        Peak speed [rad/s], reached at ``t = T/4`` (and ``3T/4``).

    Raises:
        InvalidValueError: As :func:`cosine_offset`.
    """
    _, omega = _checked(0.0, amplitude, period)
    return abs(amplitude) * omega


def cosine_peak_acceleration(amplitude: float, period: float = PAPER_PERIOD) -> float:
    """Largest ``|acceleration|`` of :func:`cosine_offset`: ``|A| (2 pi / T)^2`` [rad/s^2].

    Args:
        amplitude: ``A`` [rad].
        period: ``T`` [s], > 0.

    Returns:
        Peak acceleration magnitude [rad/s^2], at ``t = 0``, ``T/2`` and ``T``.

    Raises:
        InvalidValueError: As :func:`cosine_offset`.
    """
    _, omega = _checked(0.0, amplitude, period)
    return abs(amplitude) * omega**2


def cosine_hip_knee(
    t: ArrayLike,
    amplitude: float,
    period: float = PAPER_PERIOD,
    hip_sign: int = +1,
    knee_sign: int = -1,
    ratio: float = PAPER_HIP_KNEE_RATIO,
    derivative: int = 0,
) -> HipKneeOffsets:
    """Hip-pitch and knee-pitch offsets of the paper's lift, hip:knee = 1:``ratio``.

    ``hip = hip_sign * c(t)`` and ``knee = knee_sign * ratio * c(t)`` with ``c`` the cosine
    offset of :func:`cosine_offset` (or its derivative). The paper uses ``ratio = 2`` and
    ``T`` = :data:`PAPER_PERIOD`, sized for "about 10 cm" of lift.

    Which sign lifts the wheel depends on the robot's joint axes, not on this formula: the
    defaults (+1 hip, -1 knee: hip flexes forward, knee folds the shank back) are placeholders
    that matched a scratch Tron1-like model. Pass the signs from the robot spec, and per side
    where the axes are mirrored (LimX's Tron1 URDF has hip_L +y, hip_R -y, knee_L -y, knee_R +y).

    Args:
        t: Time since the trigger fired [s], any shape.
        amplitude: Hip amplitude ``A`` [rad], >= 0 (the direction comes from the signs); the
            hip peaks at ``2 A``, the knee at ``2 ratio A``.
        period: ``T`` [s], > 0.
        hip_sign: +1 or -1, the hip-pitch direction that lifts the wheel.
        knee_sign: +1 or -1, the knee-pitch direction that lifts the wheel.
        ratio: Knee amplitude over hip amplitude [-], > 0.
        derivative: 0 for offsets [rad], 1 for velocities [rad/s], 2 for accelerations
            [rad/s^2].

    Returns:
        ``HipKneeOffsets(hip, knee)``, each the shape of ``t``.

    Raises:
        InvalidValueError: A sign other than +-1, a negative amplitude, a non-positive ratio, a
            derivative order other than 0, 1, 2, or any error of :func:`cosine_offset`.
    """
    for name, sign in (("hip_sign", hip_sign), ("knee_sign", knee_sign)):
        if sign not in (-1, 1):
            raise InvalidValueError(name, sign, "+1 or -1", "take the sign from the robot's axes")
    if not (math.isfinite(amplitude) and amplitude >= 0.0):
        raise InvalidValueError(
            "amplitude", amplitude, ">= 0 rad (finite)", "put the direction in hip_sign/knee_sign"
        )
    if not (math.isfinite(ratio) and ratio > 0.0):
        raise InvalidValueError("ratio", ratio, "> 0 (the paper uses 2.0)")
    functions = (cosine_offset, cosine_offset_velocity, cosine_offset_acceleration)
    if derivative not in (0, 1, 2):
        raise InvalidValueError("derivative", derivative, "0, 1 or 2")
    base = functions[derivative](t, amplitude, period)
    return HipKneeOffsets(hip=hip_sign * base, knee=(knee_sign * ratio) * base)


def _checked(t: ArrayLike, amplitude: float, period: float) -> tuple[NDArray[np.float64], float]:
    """Validate the common arguments; return ``t`` as a float array and ``omega = 2 pi / T``."""
    if not (math.isfinite(period) and period > 0.0):
        raise InvalidValueError(
            "period", period, "> 0 s (finite)", f"the paper uses T = {PAPER_PERIOD:g} s"
        )
    if not math.isfinite(amplitude):
        raise InvalidValueError("amplitude", amplitude, "a finite angle [rad]")
    time = np.asarray(t, dtype=np.float64)
    if np.isnan(time).any():
        raise InvalidValueError("t", "array with NaN", "no NaN [s]")
    return time, 2.0 * math.pi / period
