"""The actuator fields no URDF carries (``models.urdf_import.assumed_fields``): Tron1's, scaled.

A robot's wheel command per unit action must mean the same to its balance as Tron1's: the same
rim speed in units of a pendulum's speed ``sqrt(g L)`` of its leg length ``L`` (with Tron1's
rim speed in m/s, the hobby biped never learned to balance: docs/EXPERIMENTS.md run 32).
"""

from __future__ import annotations

import math

import pytest

from models.presets import tron1
from models.urdf_import import assumed_fields


def test_tron1s_own_size_gives_tron1s_fields() -> None:
    ref = tron1()
    length = ref.thigh_length + ref.shank_length
    fields = assumed_fields(
        ref.total_mass, length, ref.wheel_radius, ref.wheel_inertia_axial, "pneumatic"
    )
    for name in ("leg_kp", "leg_kd", "wheel_kd", "leg_action_scale", "wheel_action_scale"):
        assert fields[name] == pytest.approx(getattr(ref, name), rel=1e-12), name


@pytest.mark.parametrize(("length_ratio", "radius_ratio"), [(0.35, 0.24), (1.5, 2.0)])
def test_the_rim_speed_per_unit_action_is_tron1s_in_pendulum_units(
    length_ratio: float, radius_ratio: float
) -> None:
    ref = tron1()
    ref_length = ref.thigh_length + ref.shank_length
    length, radius = ref_length * length_ratio, ref.wheel_radius * radius_ratio
    fields = assumed_fields(3.0, length, radius, 4e-5, "solid")

    def froude(scale: float, r: float, leg: float) -> float:
        return scale * r / math.sqrt(9.81 * leg)

    assert froude(fields["wheel_action_scale"], radius, length) == pytest.approx(
        froude(ref.wheel_action_scale, ref.wheel_radius, ref_length), rel=1e-12
    )
    # A shorter leg: less rim speed per unit action than Tron1's 1.27 m/s.
    rim = fields["wheel_action_scale"] * radius
    assert (rim < ref.wheel_action_scale * ref.wheel_radius) == (length_ratio < 1)
