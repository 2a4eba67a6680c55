import dataclasses
import math

import numpy as np
import pytest

from learning.env_state import EnvState
from learning.reward_terms import SLOT
from learning.rewards import (
    LIFTING_TERMS,
    PARAMETER_FIELDS,
    REWARD_TERMS,
    STAGE2_SAME_FOOT_X,
    TRON1_LEG_LOWER,
    TRON1_LEG_UPPER,
    RewardConfig,
    _wheel_spacing,
    compute_rewards,
    reference_rewards,
    tracking_potentials,
)
from models.errors import InvalidValueError
from models.names import LEG_JOINT_KINDS, SIDES, side_range
from models.presets import get_robot

TRON1 = get_robot("tron1")
#: The Tron1 preset's rewards: the paper's Table II with the preset's robot-dependent
#: parameters (``test_for_robot_is_the_default_for_tron1_and_scales_for_r0``: the defaults).
CFG = RewardConfig.for_robot(TRON1)
#: Half the preset's wheel spacing at the default pose [m]: a wheel's lateral place standing.
HALF_SPACING = _wheel_spacing(TRON1) / 2

TABLE_II = [
    "lin_vel_tracking_x", "lin_vel_tracking_y", "lin_vel_tracking_x_pb", "lin_vel_tracking_y_pb",
    "ang_vel_tracking", "ang_vel_tracking_pb", "tracking_target_pos", "feet_air_time",
    "feet_contact_number", "feet_clearance",
    "nominal_foot_position", "default_pose", "feet_distance", "wheel_zero_velocity",
    "same_foot_x_position", "base_height", "orientation", "wheel_spin", "opposite_base_vel",
    "opposite_wheel_vel",
    "lin_vel_z", "ang_vel_xy", "torques", "dof_acc", "dof_vel", "action_rate", "action_smooth",
    "collision", "feet_contact_forces", "dof_pos_limits",
]  # fmt: skip


def term(name, state, config=CFG):
    return REWARD_TERMS[name](state, config)


def zeros(n=1):
    """An at-rest state whose potentials are filled as the env would fill them."""
    state = EnvState.zeros(n)
    state.potential = tracking_potentials(state)
    state.potential_prev = state.potential.copy()
    return state


def yaw_quat(yaw):
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def random_state(n, seed):
    rng = np.random.default_rng(seed)
    state = EnvState.zeros(n, dt=0.02)
    for f in dataclasses.fields(state):
        value = getattr(state, f.name)
        if not isinstance(value, np.ndarray) or value.dtype.kind == "i":
            continue  # the joint layout's index arrays stay LimX's
        if value.dtype == bool:
            new = rng.random(value.shape) < 0.5
        else:
            new = rng.normal(size=value.shape)
        setattr(state, f.name, new)
    state.base_quat /= np.linalg.norm(state.base_quat, axis=1, keepdims=True)
    state.wheel_radius = rng.uniform(0.05, 0.15, n)
    state.penalised_contact = np.abs(state.penalised_contact) * 3
    state.air_time = np.abs(state.air_time)
    return state


def busy_state(n=200, seed=7):
    """A random state where every term is non-zero somewhere (every gate open in some envs)."""
    state = random_state(n, seed)
    state.lifting[: n // 4] = state.lift_active[: n // 4] = True
    state.first_contact[:5] = True
    state.wheel_clearance[:] = np.linspace(-0.05, 0.4, 2 * n).reshape(n, 2)  # across the band
    state.wheel_clearance[:5] = 0.1
    state.commands[5] = 0.0  # sign(0) of the opposite-velocity terms
    state.qd[6:12, [3, 7]] *= 30.0  # wheels spinning faster than they move
    state.wheel_force[12:20, :, 2] = 500.0  # above feet_contact_force_max
    return state


# --- The table ---------------------------------------------------------------------------------
def test_table_ii_terms_in_order_each_with_a_weight():
    # Table II has 30 rows (the brief and FACTS.md say 28); ours follow, off by default.
    assert list(REWARD_TERMS) == [*TABLE_II, "landing_speed"]
    assert len(TABLE_II) == 30
    assert CFG.landing_speed == 0.0
    weights = {f.name for f in dataclasses.fields(RewardConfig)}
    assert set(TABLE_II) <= weights
    assert set(LIFTING_TERMS) == {
        "tracking_target_pos", "feet_air_time", "feet_contact_number", "feet_clearance",
    }  # fmt: skip


def test_paper_coefficients_and_stage2():
    assert CFG.lin_vel_tracking_x == 1.2
    assert CFG.ang_vel_tracking_pb == 0.5
    assert CFG.collision == -50.0
    assert CFG.dof_pos_limits == -2.0
    assert CFG.dof_acc == -2.5e-7
    assert CFG.same_foot_x_position == 0.0  # Stage I
    assert CFG.stage2().same_foot_x_position == STAGE2_SAME_FOOT_X == -2.0
    assert CFG.stage2().lin_vel_tracking_x == 1.2


def test_tron1_limits_are_the_presets_mirrored_on_the_right_leg():
    # abad keeps its sign, hip and knee flip: R hip range is -(L hip range) reversed.
    (abad_lo, abad_hi), (hip_lo, hip_hi), (knee_lo, knee_hi) = (
        getattr(TRON1, f"{kind}_range") for kind in LEG_JOINT_KINDS
    )
    assert TRON1_LEG_LOWER == (abad_lo, hip_lo, knee_lo, abad_lo, -hip_hi, -knee_hi)
    assert TRON1_LEG_UPPER == (abad_hi, hip_hi, knee_hi, abad_hi, -hip_lo, -knee_lo)
    assert (CFG.leg_lower, CFG.leg_upper) == (TRON1_LEG_LOWER, TRON1_LEG_UPPER)


def test_every_row_has_a_weight_field_and_every_other_field_is_a_parameter():
    fields = {f.name: f for f in dataclasses.fields(RewardConfig)}
    for name in REWARD_TERMS:
        assert isinstance(getattr(CFG, name), float), name
    assert set(fields) == set(REWARD_TERMS) | set(PARAMETER_FIELDS)
    assert not set(REWARD_TERMS) & set(PARAMETER_FIELDS)
    for name, row in REWARD_TERMS.items():
        assert row.name == name and set(row.params) <= set(PARAMETER_FIELDS), name
    # The compiled pass's columns are the table's order.
    assert list(SLOT._fields) == list(REWARD_TERMS)
    assert list(SLOT) == list(range(len(REWARD_TERMS)))


@pytest.mark.parametrize(
    "change",
    [
        {"feet_distance_min": 0.5, "feet_distance_max": 0.4},
        {"feet_clearance_min": 0.3, "feet_clearance_max": 0.3},
        {"nominal_foot_sigma_z": 0.0},
        {"soft_dof_pos_limit": 1.2},
        {"leg_lower": (0.0,) * 5},
        {"leg_lower": TRON1_LEG_UPPER, "leg_upper": TRON1_LEG_LOWER},
    ],
)
def test_config_rejects_bad_parameters(change):
    with pytest.raises(InvalidValueError):
        RewardConfig(**change)


def test_config_accepts_arrays_and_stays_hashable():
    config = RewardConfig(leg_lower=np.array(TRON1_LEG_LOWER), leg_upper=np.array(TRON1_LEG_UPPER))
    assert config == CFG
    assert hash(config) == hash(CFG)


# --- compute_rewards --------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_total_is_exactly_the_sum_of_weighted_terms(seed):
    state = random_state(64, seed)
    total, terms = compute_rewards(state, CFG)
    assert list(terms) == list(REWARD_TERMS)
    assert total.shape == (64,)
    np.testing.assert_array_equal(total, sum(terms.values(), np.zeros(64)))
    for name, value in terms.items():
        assert value.shape == (64,)
        # The compiled pass against the numpy definition: equal to rounding (exp's last bit).
        expected = getattr(CFG, name) * term(name, state)
        np.testing.assert_allclose(value, expected, rtol=1e-13, atol=1e-300, err_msg=name)


@pytest.mark.parametrize(
    "config",
    [
        CFG,
        CFG.stage2(),
        RewardConfig(nominal_foot_z=-0.7, yaw_tracking_sharpness=4, landing_speed=-10.0),
    ],
)
@pytest.mark.parametrize("penalty_scale", [1.0, 0.3])
def test_compiled_rewards_agree_with_the_numpy_reference(config, penalty_scale):
    state = busy_state()
    total, terms = compute_rewards(state, config, penalty_scale)
    ref_total, ref_terms = reference_rewards(state, config, penalty_scale)
    assert list(terms) == list(ref_terms) == list(REWARD_TERMS)
    np.testing.assert_allclose(total, ref_total, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(total, sum(terms.values(), np.zeros(state.num_envs)))
    for name in REWARD_TERMS:
        np.testing.assert_allclose(terms[name], ref_terms[name], rtol=1e-13, atol=1e-300)
        if getattr(config, name) != 0:  # not vacuous
            assert np.any(terms[name] != 0), name


def _changed_by(name: str, value: object) -> tuple[set[str], set[str]]:
    """Terms whose (unit-weight) value changes when parameter ``name`` becomes ``value``:
    through the numpy rows and through the compiled pass."""
    ones = {row: 1.0 for row in REWARD_TERMS}
    base = RewardConfig(**ones)
    other = dataclasses.replace(base, **{name: value})
    state = busy_state(200, 3)
    out = []
    for fn in (reference_rewards, compute_rewards):
        _, a = fn(state, base)
        _, b = fn(state, other)
        out.append({row for row in REWARD_TERMS if not np.array_equal(a[row], b[row])})
    return out[0], out[1]


@pytest.mark.parametrize("name", PARAMETER_FIELDS)
def test_each_rows_parameters_are_exactly_those_that_change_it(name):
    current = getattr(CFG, name)
    if isinstance(current, tuple):  # a joint limit vector: widen every range by 0.1 rad
        value: object = tuple(v + (0.1 if name == "leg_upper" else -0.1) for v in current)
    elif current is None:  # nominal_foot_z: a fixed height instead of the derived one
        value = -0.6
    else:
        value = current * (1.5 if name.endswith("_max") else 0.5)  # stays valid
    declared = {row for row, term in REWARD_TERMS.items() if name in term.params}
    numpy_changed, compiled_changed = _changed_by(name, value)
    assert numpy_changed == compiled_changed == declared


def test_weights_are_not_scaled_by_dt():
    state = random_state(8, 0)
    _, a = compute_rewards(state, CFG)
    state.dt = 0.005
    _, b = compute_rewards(state, CFG)
    np.testing.assert_array_equal(a["torques"], b["torques"])


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_no_nan_on_random_and_resting_states(seed):
    state = zeros(16) if seed is None else random_state(256, seed)
    total, terms = compute_rewards(state, CFG.stage2())
    assert np.all(np.isfinite(total))
    assert all(np.all(np.isfinite(v)) for v in terms.values())


def test_missing_potentials_raise_a_clear_error():
    state = EnvState.zeros(3)
    state.potential = np.zeros((0, 3))  # the field's default when the env does not fill it
    with pytest.raises(InvalidValueError, match="tracking_potentials"):
        compute_rewards(state, CFG)


# --- Task terms -------------------------------------------------------------------------------
def test_perfect_tracking_gives_one():
    state = zeros(2)
    state.commands[:] = [0.8, -0.2, 0.5]
    state.base_lin_vel[:, :2] = [0.8, -0.2]
    state.base_ang_vel[:, 2] = 0.5
    for name in ("lin_vel_tracking_x", "lin_vel_tracking_y", "ang_vel_tracking"):
        np.testing.assert_allclose(term(name, state), 1.0)


def test_tracking_kernels_on_a_hand_computed_error():
    state = zeros()
    state.commands[0] = [1.0, 0.0, 0.3]
    state.base_lin_vel[0, :2] = [0.9, 0.1]
    state.base_ang_vel[0, 2] = 0.2
    # x, y: exp(-20 * 0.1^2) = exp(-0.2); yaw (|.| as the paper writes): exp(-20 * 0.1) = exp(-2).
    np.testing.assert_allclose(term("lin_vel_tracking_x", state), math.exp(-0.2))
    np.testing.assert_allclose(term("lin_vel_tracking_y", state), math.exp(-0.2))
    np.testing.assert_allclose(term("ang_vel_tracking", state), math.exp(-2.0))
    np.testing.assert_allclose(tracking_potentials(state)[0], [math.exp(-0.2)] * 2 + [math.exp(-2)])


def test_potential_based_terms_are_the_potential_difference_over_dt():
    state = zeros(2)
    state.dt = 0.02
    state.potential = np.array([[0.9, 0.5, 0.2], [0.1, 0.1, 0.1]])
    state.potential_prev = np.array([[0.8, 0.6, 0.2], [0.1, 0.3, 0.0]])
    # (0.9 - 0.8) / 0.02 = 5; (0.5 - 0.6) / 0.02 = -5; (0.1 - 0.3) / 0.02 = -10; 0.1 / 0.02 = 5
    np.testing.assert_allclose(term("lin_vel_tracking_x_pb", state), [5.0, 0.0])
    np.testing.assert_allclose(term("lin_vel_tracking_y_pb", state), [-5.0, -10.0])
    np.testing.assert_allclose(term("ang_vel_tracking_pb", state), [0.0, 5.0])


def test_lifting_terms_are_zero_without_an_active_lift():
    state = random_state(128, 7)
    state.lift_active[:] = False
    for name in LIFTING_TERMS:
        np.testing.assert_array_equal(term(name, state), 0.0)
    state.lift_active[:] = True
    assert all(np.any(term(name, state) != 0.0) for name in LIFTING_TERMS)


def test_tracking_target_pos_only_counts_lifting_legs():
    state = zeros()
    state.lift_active[0] = True
    state.lifting[0] = [True, False]
    state.q[0, [1, 2]] = [0.3, 0.4]  # L hip/knee off target by (0.3, 0.4): |e| = 0.5
    state.q[0, [5, 6]] = [1.0, 1.0]  # R is not lifting: ignored
    np.testing.assert_allclose(term("tracking_target_pos", state), math.exp(-1.0) - 0.1)
    state.lifting[0] = [False, False]  # an active lift with no lifting leg tracks nothing
    np.testing.assert_array_equal(term("tracking_target_pos", state), 0.0)


def test_feet_air_time_caps_at_half_a_second_on_first_contact():
    state = zeros()
    state.lift_active[0] = True
    state.air_time[0] = [0.3, 0.8]
    state.first_contact[0] = [True, True]
    np.testing.assert_allclose(term("feet_air_time", state), 0.3 + 0.5)
    state.first_contact[0] = [False, True]
    np.testing.assert_allclose(term("feet_air_time", state), 0.5)


def test_feet_contact_number_rewards_matching_stance_and_swing():
    state = zeros()
    state.lift_active[0] = True
    state.lifting[0] = [True, False]
    state.wheel_contact[0] = [False, True]  # L swings in the air, R stands: 1 + 1
    np.testing.assert_allclose(term("feet_contact_number", state), 2.0)
    state.wheel_contact[0] = [True, True]  # L should be in the air: 1 - 1.3
    np.testing.assert_allclose(term("feet_contact_number", state), -0.3)


@pytest.mark.parametrize(("where", "expected"), [("inside", 1.0), ("below", 0.0), ("above", 0.0)])
def test_feet_clearance_counts_swing_wheels_in_the_band(where, expected):
    lo, hi = CFG.feet_clearance_min, CFG.feet_clearance_max
    height = {"inside": (lo + hi) / 2, "below": lo / 2, "above": hi + 0.05}[where]
    state = zeros()
    state.lift_active[0] = True
    state.lifting[0] = [True, False]
    state.wheel_clearance[0] = [height, (lo + hi) / 2]  # R is in the band but not swinging
    np.testing.assert_allclose(term("feet_clearance", state), expected)


# --- Style terms ------------------------------------------------------------------------------
#: The default z_nom: a wheel under a base at the target height (EnvState.zeros' wheels).
Z_NOM = -(CFG.base_height_target - EnvState.zeros(1).wheel_radius[0])


def standing(yaw=0.0, z=Z_NOM, y=HALF_SPACING):
    """A base at the origin, rotated by ``yaw``, with wheels at (0, +-y, z) in its frame."""
    state = zeros()
    state.base_quat[0] = yaw_quat(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    for i, side in enumerate((1.0, -1.0)):
        state.wheel_pos[0, i] = [-s * side * y, c * side * y, z]
    return state


def test_nominal_foot_position():
    # z_nom = -(h_target - wheel radius) by default; yaw does not change a foot's height.
    np.testing.assert_allclose(term("nominal_foot_position", standing(yaw=1.0)), 1.0)
    state = standing(z=Z_NOM + CFG.nominal_foot_sigma_z)
    np.testing.assert_allclose(term("nominal_foot_position", state), math.exp(-1.0))
    state = standing()
    state.commands[0] = [CFG.nominal_foot_sigma_v, 0.0, 0.0]
    np.testing.assert_allclose(term("nominal_foot_position", state), math.exp(-1.0))


@pytest.mark.parametrize(
    ("where", "expected"),
    # d = 2 y, the band [d_min, d_max] of the preset's config: the preset's own stance is in it.
    [("standing", 0.0), ("narrow", 0.05), ("wide", 0.10), ("crossed", CFG.feet_distance_min + 0.1)],
)
@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, 2.5])
def test_feet_distance_is_lateral_in_the_base_frame(where, expected, yaw):
    lo, hi = CFG.feet_distance_min, CFG.feet_distance_max
    assert lo < 2 * HALF_SPACING < hi
    # "crossed": the left wheel right of the right one, d = -0.1, penalised beyond d_min.
    y = {"standing": HALF_SPACING, "narrow": (lo - 0.05) / 2, "wide": (hi + 0.1) / 2}.get(
        where, -0.05
    )
    np.testing.assert_allclose(term("feet_distance", standing(yaw=yaw, y=y)), expected, atol=1e-12)


def test_same_foot_x_position_in_the_base_frame():
    state = standing(yaw=math.pi / 2)
    state.wheel_pos[0, 0] += [0.0, 0.1, 0.0]  # base x is world +y at yaw 90 deg
    state.wheel_pos[0, 1] += [0.0, -0.1, 0.0]
    np.testing.assert_allclose(term("same_foot_x_position", state), 0.2, atol=1e-12)
    np.testing.assert_allclose(term("feet_distance", state), 0.0, atol=1e-12)


def test_default_pose_ignores_wheel_angles():
    state = zeros()
    state.q[0] = [0.1, -0.2, 0.3, 50.0, 0.0, 0.0, -0.4, -50.0]
    state.default_q[0, 2] = 0.1
    np.testing.assert_allclose(term("default_pose", state), 0.1 + 0.2 + 0.2 + 0.4)


def test_wheel_zero_velocity_only_for_swing_wheels():
    state = zeros()
    state.qd[0, [3, 7]] = [2.0, 5.0]
    np.testing.assert_allclose(term("wheel_zero_velocity", state), 1.0)
    state.lifting[0] = [True, False]
    np.testing.assert_allclose(term("wheel_zero_velocity", state), math.exp(-4.0))


def test_base_height_and_orientation():
    state = zeros()
    state.base_height[0] = CFG.base_height_target - 0.05
    state.projected_gravity[0] = [0.1, -0.2, -0.97]
    np.testing.assert_allclose(term("base_height", state), 0.05)
    np.testing.assert_allclose(term("orientation", state), 0.01 + 0.04)


def test_wheel_spin_penalises_a_rim_faster_than_the_wheel():
    state = zeros()
    state.wheel_radius[:] = TRON1.wheel_radius
    state.qd[0, [3, 7]] = [10.0, 10.0]
    rim = 10.0 * TRON1.wheel_radius  # 1.27 m/s
    state.wheel_vel[0, 0] = [rim, 0.0, 0.0]  # L rolls: 0.8 rim - rim - 0.1 < 0
    # R skids in place: 0.8 rim - 0 - 0.1
    np.testing.assert_allclose(term("wheel_spin", state), 0.8 * rim - 0.1)


@pytest.mark.parametrize(
    ("command", "vx", "expected"),
    [(1.0, -0.5, 0.5), (1.0, 0.5, 0.0), (0.0, -1.0, 0.0), (-1.0, 0.3, 0.3), (-1.0, -0.3, 0.0)],
)
def test_opposite_base_vel_only_against_the_command(command, vx, expected):
    state = zeros()
    state.commands[0, 0] = command
    state.base_lin_vel[0, 0] = vx
    np.testing.assert_allclose(term("opposite_base_vel", state), expected)


def test_opposite_wheel_vel():
    state = zeros()
    state.commands[0, 0] = 1.0
    state.qd[0, [3, 7]] = [-2.0, 3.0]
    np.testing.assert_allclose(term("opposite_wheel_vel", state), 2.0)
    state.commands[0, 0] = 0.0
    np.testing.assert_allclose(term("opposite_wheel_vel", state), 0.0)


# --- Regularisation terms ---------------------------------------------------------------------
def test_squared_regularisers():
    state = zeros()
    state.base_lin_vel[0] = [1.0, 1.0, 0.5]
    state.base_ang_vel[0] = [0.3, 0.4, 9.0]
    state.tau[0, :2] = [3.0, 4.0]
    state.qdd[0, 7] = 10.0
    state.qd[0, [0, 3]] = [1.0, 2.0]
    np.testing.assert_allclose(term("lin_vel_z", state), 0.25)
    np.testing.assert_allclose(term("ang_vel_xy", state), 0.25)
    np.testing.assert_allclose(term("torques", state), 25.0)
    np.testing.assert_allclose(term("dof_acc", state), 100.0)
    np.testing.assert_allclose(term("dof_vel", state), 5.0)


def test_action_rate_and_smoothness_hand_computed():
    state = zeros()
    state.actions[0, :2] = [1.0, 0.0]
    state.last_actions[0, :2] = [0.5, 1.0]
    state.last_last_actions[0, :2] = [0.0, 0.5]
    # rate: (1 - 0.5)^2 + (0 - 1)^2 = 0.25 + 1 = 1.25
    # smooth: (1 - 2*0.5 + 0)^2 + (0 - 2*1 + 0.5)^2 = 0 + 2.25 = 2.25
    np.testing.assert_allclose(term("action_rate", state), 1.25)
    np.testing.assert_allclose(term("action_smooth", state), 2.25)
    _, terms = compute_rewards(state, CFG)
    np.testing.assert_allclose(terms["action_rate"], CFG.action_rate * 1.25)


def test_collision_counts_bodies_above_one_newton():
    state = zeros()
    state.penalised_contact[0] = [0.0, 0.5, 1.0, 1.01, 50.0, 0.0, 300.0]
    np.testing.assert_allclose(term("collision", state), 3.0)


def test_feet_contact_forces_on_the_mean_vertical_force():
    limit = CFG.feet_contact_force_max  # the preset's (220 N for Tron1's 22.3 kg)
    state = zeros()
    state.wheel_force[0, :, 2] = [limit + 80.0, limit + 80.0]
    np.testing.assert_allclose(term("feet_contact_forces", state), 80.0)
    state.wheel_force[0, :, 2] = [limit + 80.0, limit - 100.0]  # mean 10 N under the limit
    np.testing.assert_allclose(term("feet_contact_forces", state), 0.0)


def test_landing_speed_counts_only_downward_touchdowns():
    state = zeros(4)
    state.wheel_vel[:, :, 2] = [[-0.8, -0.3], [-0.8, -0.3], [0.4, -0.2], [-1.0, -1.0]]
    state.first_contact[0] = [True, True]  # both land: 0.8 + 0.3
    state.first_contact[1] = [False, True]  # only R lands
    state.first_contact[2] = [True, True]  # L moving up (a bounce off): 0; R lands at 0.2
    np.testing.assert_allclose(term("landing_speed", state), [1.1, 0.3, 0.2, 0.0])
    # Off by default: the paper's total is unchanged whatever the landings.
    total, terms = compute_rewards(state, CFG)
    assert np.all(terms["landing_speed"] == 0.0)
    on, _ = compute_rewards(state, RewardConfig(landing_speed=-10.0))
    np.testing.assert_allclose(on - total, -10.0 * np.array([1.1, 0.3, 0.2, 0.0]), atol=1e-12)


def test_dof_pos_limits_zero_inside_and_growing_outside():
    hard = RewardConfig(soft_dof_pos_limit=1.0)
    state = zeros(4)
    state.q[1, 1] = TRON1_LEG_UPPER[1] + 0.1  # L hip 0.1 rad above its limit
    state.q[2, 6] = TRON1_LEG_LOWER[5] - 0.2  # R knee 0.2 rad below
    state.q[3, 1] = TRON1_LEG_UPPER[1] + 0.3
    state.q[:, [3, 7]] = 100.0  # wheels have no limit
    np.testing.assert_allclose(term("dof_pos_limits", state, hard), [0.0, 0.1, 0.2, 0.3])
    # Soft 0.95: the hip's soft upper limit sits 0.025 * range inside the hard one.
    margin = (1 - CFG.soft_dof_pos_limit) / 2 * (TRON1_LEG_UPPER[1] - TRON1_LEG_LOWER[1])
    np.testing.assert_allclose(term("dof_pos_limits", state)[[0, 1]], [0.0, 0.1 + margin])


def test_penalty_scale_scales_exactly_the_negative_weight_terms():
    state = random_state(64, seed=11)
    state.potential = tracking_potentials(state)
    _, full = compute_rewards(state, CFG)
    total, scaled = compute_rewards(state, CFG, penalty_scale=0.25)
    for name, value in scaled.items():
        factor = 0.25 if getattr(CFG, name) < 0 else 1.0
        np.testing.assert_allclose(value, factor * full[name], err_msg=name)
    np.testing.assert_allclose(total, sum(scaled.values()))
    assert any(getattr(CFG, n) < 0 and np.any(full[n] != 0) for n in full)


def test_tracking_sharpness_sets_the_kernel_of_terms_and_potentials():
    state = zeros(1)
    state.commands[0] = [0.5, 0.0, 0.0]
    soft = RewardConfig(tracking_sharpness=4.0)
    assert term("lin_vel_tracking_x", state, soft)[0] == pytest.approx(math.exp(-4 * 0.25))
    assert term("lin_vel_tracking_x", state)[0] == pytest.approx(math.exp(-20 * 0.25))
    assert tracking_potentials(state, 4.0)[0, 0] == pytest.approx(math.exp(-1.0))
    state.commands[0] = [0.0, 0.0, 0.5]
    yaw = RewardConfig(yaw_tracking_sharpness=4.0)
    assert term("ang_vel_tracking", state, yaw)[0] == pytest.approx(math.exp(-2.0))
    assert term("lin_vel_tracking_x", state, yaw)[0] == pytest.approx(1.0)
    assert yaw.potentials(state)[0, 2] == pytest.approx(math.exp(-2.0))


def test_for_robot_is_the_default_for_tron1_and_scales_for_r0():
    assert RewardConfig.for_robot(TRON1) == RewardConfig() == CFG
    r0 = get_robot("r0")  # 65 kg, wheels 0.40 m apart (Tron1: 22.3 kg, 0.297 m)
    r0_spacing = _wheel_spacing(r0)
    config = RewardConfig.for_robot(r0, feet_clearance_max=0.2)
    mass_ratio = r0.total_mass / TRON1.total_mass
    assert config.feet_contact_force_max == pytest.approx(CFG.feet_contact_force_max * mass_ratio)
    assert (config.leg_lower, config.leg_upper) == tuple(
        tuple(
            side_range(k, side, getattr(r0, f"{k}_range"))[i]
            for side in SIDES
            for k in LEG_JOINT_KINDS
        )
        for i in (0, 1)
    )
    assert config.feet_distance_min < r0_spacing < config.feet_distance_max  # r0's own stance
    assert not CFG.feet_distance_min < r0_spacing < CFG.feet_distance_max  # Tron1's band: not
    width = r0_spacing / _wheel_spacing(TRON1)
    assert config.feet_distance_min == pytest.approx(CFG.feet_distance_min * width)
    assert config.feet_distance_max == pytest.approx(CFG.feet_distance_max * width)
    assert config.feet_clearance_max == 0.2  # overrides come last
    # The same backward rim speed and the same overload relative to the weight cost the same.
    rim, overload = 0.3, 0.5  # m/s backwards; fraction of F_max above F_max
    for spec, cfg in ((get_robot("tron1"), CFG), (r0, config)):
        cost = cfg.opposite_wheel_vel * rim / spec.wheel_radius
        assert cost == pytest.approx(CFG.opposite_wheel_vel * rim / TRON1.wheel_radius)
        cost = cfg.feet_contact_forces * overload * cfg.feet_contact_force_max
        assert cost == pytest.approx(
            CFG.feet_contact_forces * overload * CFG.feet_contact_force_max
        )
    lower = get_robot("tron1", hip_range=(-0.5, 1.0))  # a changed preset moves the limits
    assert RewardConfig.for_robot(lower).leg_lower[1] == -0.5
    assert RewardConfig.for_robot(lower).leg_upper[4] == 0.5  # the right hip mirrored
