"""Wheel-step distances on hand-placed wheels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.clearance import (
    contact_offset,
    edge_clearance,
    reaches_tread,
    wheel_step_clearance,
)

R, H, EDGE, TREAD = 0.1, 0.15, 1.0, 0.3


@pytest.mark.parametrize(
    ("x", "z", "expected"),
    [
        (0.0, 0.1, 0.0),  # resting on the floor far before the step
        (0.9, 0.1, 0.0),  # touching the riser face (centre r before it) and the floor
        (0.85, 0.15, 0.05),  # 5 cm before the riser face and 5 cm above the floor
        (1.1, 0.25, 0.0),  # resting on the first tread
        (1.1, 0.30, 0.05),  # 5 cm above the first tread
        (1.0 - 0.06, H + 0.08, 0.0),  # exactly r from the corner (3-4-5 triangle)
        (1.05, 0.15, -0.1),  # centre on the tread surface: penetrates by r
        (1.15, 0.30, 0.05),  # 5 cm before riser 2 (at 1.3) and 5 cm above tread 1
    ],
)
def test_hand_placed_wheels(x: float, z: float, expected: float) -> None:
    got = wheel_step_clearance(np.array([x]), np.array([z]), R, H, EDGE, TREAD)[0]
    assert got == pytest.approx(expected, abs=1e-12)


def test_contact_offset_on_riser_and_corner() -> None:
    assert contact_offset(0.127, 0.20) == pytest.approx(0.127)
    assert contact_offset(0.127, 0.05) == pytest.approx(math.sqrt(0.127**2 - 0.077**2))


def test_edge_clearance_and_reaches_tread() -> None:
    t = np.linspace(0, 1, 5)
    # Up the riser face, over the corner with 3 cm to spare, onto the tread.
    x = np.array([0.9, 0.9, 0.95, 1.1, 1.2])
    z = np.array([0.1, 0.2, 0.3, 0.3, 0.25])
    assert reaches_tread(x, z, R, H, EDGE, TREAD)
    corner_gap = min(np.hypot(x[1:] - EDGE, z[1:] - H) - R)
    assert edge_clearance(t, x, z, R, H, EDGE, TREAD, after=0.2) == pytest.approx(corner_gap)
    # Straight through the riser: not onto the tread, and the clearance is the penetration.
    x2 = np.array([0.9, 1.0, 1.1, 1.2, 1.3])
    z2 = np.full(5, 0.1)
    assert not reaches_tread(x2, z2, R, H, EDGE, TREAD)
    assert edge_clearance(t, x2, z2, R, H, EDGE, TREAD) < -0.09
