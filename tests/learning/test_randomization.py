"""Domain randomisation (paper, Table III): ranges, nominal rows, physics, pushes, determinism."""

from __future__ import annotations

import dataclasses

import mujoco
import mujoco.batch
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from learning.randomization import (
    MAX_DAMPING_RATIO,
    MIN_DAMPING_RATIO,
    ROWS,
    DomainRandomizer,
    RandomizationConfig,
    restitution_damping_ratio,
    restitution_to_solref,
)
from models.errors import InvalidValueError
from models.mjcf import build_mjcf
from models.presets import get_robot

N = 64
SIM_DT = 0.005
BASE, WHEELS = "base_Link", ("wheel_L_Link_geom", "wheel_R_Link_geom")
#: Model field each row writes (None: a per-env array only).
FIELDS = {
    "payload_mass": "body_mass",
    "com_shift": "body_ipos",
    "inertia": "body_inertia",
    "friction": "geom_friction",
    "restitution": "geom_solref",
}
ARRAYS = {
    "kp_factor": ("kp_factor", 1.0),
    "kd_factor": ("kd_factor", 1.0),
    "motor_torque": ("torque_factor", 1.0),
    "default_dof_pos": ("default_offset", 0.0),
    "step_delay": ("delay_steps", 0),
}
BOUNCE_XML = """<mujoco><option timestep="0.005"/><worldbody>
<geom name="floor" type="plane" size="5 5 .1"/>
<body name="ball" pos="0 0 0.5"><freejoint/><geom name="wheel" type="cylinder" size="0.1 0.05"
zaxis="0 1 0" mass="1" priority="1" solref="0.02 1" solimp="0.9 0.95 0.001"/></body>
</worldbody></mujoco>"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(build_mjcf(get_robot("tron1")))


def _randomizer(
    model: mujoco.MjModel, config: RandomizationConfig | None = None, seed: int = 0, n: int = N
) -> DomainRandomizer:
    batch = mujoco.batch.Batch(model, n, persistent=True)
    rng = np.random.default_rng(seed)
    return DomainRandomizer(config or RandomizationConfig(), model, batch, rng, SIM_DT)


def _fields(r: DomainRandomizer, name: str) -> np.ndarray:
    """(N, ...) per-simulation values of model field ``name``, expanded or not."""
    values = r.batch.expanded(name)
    nominal = getattr(r.model, name)
    return np.broadcast_to(nominal, (r.num_envs, *nominal.shape)) if values is None else values


def _assert_in_ranges(r: DomainRandomizer, model: mujoco.MjModel) -> None:
    cfg, base = r.config, model.body(BASE).id
    wheels = [model.geom(g).id for g in WHEELS]
    payload = _fields(r, "body_mass")[:, base] - model.body_mass[base]
    assert np.all((payload >= -0.5) & (payload <= 2.0))
    shift = _fields(r, "body_ipos")[:, base] - model.body_ipos[base]
    bound = np.array([0.03, 0.02, 0.03]) + 1e-12
    assert np.all(np.abs(shift) <= bound)
    ratio = _fields(r, "body_inertia")[:, 1:] / model.body_inertia[1:]
    assert np.all((ratio >= 0.8) & (ratio <= 1.2))
    friction = _fields(r, "geom_friction")[:, wheels, 0]
    assert np.all((friction >= 0.2) & (friction <= 1.6))
    solref = _fields(r, "geom_solref")[:, wheels]
    assert np.all((solref[..., 1] >= MIN_DAMPING_RATIO) & (solref[..., 1] <= MAX_DAMPING_RATIO))
    np.testing.assert_allclose(solref[..., 0] * solref[..., 1], 0.02 * 1.0)  # nominal stiffness
    for name in ("kp_factor", "kd_factor", "torque_factor"):
        values = getattr(r, name)
        assert values.shape == (N, 8) and np.all((values >= 0.8) & (values <= 1.2))
    assert np.all(np.abs(r.default_offset) <= 0.05) and np.all(r.default_offset[:, [3, 7]] == 0)
    assert r.delay_steps.shape == (N,) and set(np.unique(r.delay_steps)) <= {0, 1, 2, 3, 4}
    tilt = Rotation.from_matrix(r.imu_rotation).as_euler("xyz", degrees=True)
    assert np.all(np.abs(tilt) <= 1.2 + 1e-9)
    assert cfg.enabled


def test_every_sampled_value_lies_in_its_table_iii_range(model: mujoco.MjModel) -> None:
    r = _randomizer(model)
    r.sample()
    _assert_in_ranges(r, model)
    assert r.delay_range == (0, 4)  # [0, 20] ms at 5 ms physics steps


def test_resampling_starts_from_the_nominal_model(model: mujoco.MjModel) -> None:
    r = _randomizer(model)
    for _ in range(10):  # ten cumulative payloads would leave [-0.5, 2] kg
        r.sample()
        _assert_in_ranges(r, model)
    ids = np.arange(0, N, 2)
    before = r.batch.expanded("body_mass").copy()
    r.sample(ids)
    after = r.batch.expanded("body_mass")
    np.testing.assert_array_equal(after[1::2], before[1::2])  # other envs untouched
    assert np.all(after[ids, 1] != before[ids, 1])


def test_envs_get_different_values(model: mujoco.MjModel) -> None:
    r = _randomizer(model)
    r.sample()
    for values in (r.payload, r.friction, r.restitution, r.kp_factor[:, 0], r.com_shift[:, 0]):
        assert np.unique(values).size == N
    assert np.unique(r.delay_steps).size == 5


@pytest.mark.parametrize("row", ROWS)
def test_a_row_turned_off_stays_nominal(model: mujoco.MjModel, row: str) -> None:
    r = _randomizer(model, dataclasses.replace(RandomizationConfig(), **{row: False}))
    r.sample()
    assert r.to_dict()[row] is None
    if row in FIELDS:
        assert r.batch.expanded(FIELDS[row]) is None
        for i in (0, N - 1):
            np.testing.assert_array_equal(
                getattr(r.batch.get_model(i), FIELDS[row]), getattr(model, FIELDS[row])
            )
    if row in ARRAYS:
        name, neutral = ARRAYS[row]
        assert np.all(getattr(r, name) == neutral)
    if row == "imu_offset":
        np.testing.assert_array_equal(r.imu_rotation, np.broadcast_to(np.eye(3), (N, 3, 3)))
    others = _randomizer(model)
    others.sample()
    for name in ("payload", "kd_factor", "torque_factor"):  # other rows draw the same numbers
        if row not in ("payload_mass", "kd_factor", "motor_torque"):
            np.testing.assert_array_equal(getattr(r, name), getattr(others, name))


def test_all_off_is_the_nominal_model(model: mujoco.MjModel) -> None:
    r = _randomizer(model, RandomizationConfig.off())
    r.sample()
    for field in FIELDS.values():
        assert r.batch.expanded(field) is None
    assert np.all(r.kp_factor == 1) and np.all(r.delay_steps == 0)
    assert not r.push(np.full(N, 400), 0.02).any()
    assert all(v is None for k, v in r.to_dict().items() if k != "enabled")
    master = _randomizer(model, dataclasses.replace(RandomizationConfig(), enabled=False))
    master.sample()
    assert master.batch.expanded("body_mass") is None and np.all(master.torque_factor == 1)


def test_base_mass_is_nominal_plus_payload_and_physics_follows(model: mujoco.MjModel) -> None:
    only_payload = dataclasses.replace(RandomizationConfig.off(), enabled=True, payload_mass=True)
    r = _randomizer(model, only_payload, n=8)
    r.sample()
    base = model.body(BASE).id
    for i in range(8):
        sim = r.batch.get_model(i)
        assert sim.body_mass[base] == model.body_mass[base] + r.payload[i]
        # set_const ran: the derived subtree mass follows the payload
        assert sim.body_subtreemass[base] == pytest.approx(
            model.body_subtreemass[base] + r.payload[i]
        )
    nominal = _randomizer(model, RandomizationConfig.off(), n=8)
    for batch in (r.batch, nominal.batch):
        batch.reset(keyframe=0)
        batch.step(nstep=60)
    height, nominal_height = r.batch.qpos[:, 2], nominal.batch.qpos[:, 2]
    assert np.ptp(nominal_height) == 0.0  # identical sims stay identical
    assert np.unique(height).size == 8  # each payload sags the unactuated robot differently
    heavier = np.argsort(r.payload)
    assert np.all(np.diff(height[heavier]) < 0)


def test_pushes_fire_every_8_s_per_env_and_add_at_most_1_m_s(model: mujoco.MjModel) -> None:
    r = _randomizer(model)
    dt = 0.02  # 50 Hz policy: a push every 400 steps
    reset_at = np.arange(N) * 7  # each env's reset time, in policy steps
    pushes = np.zeros(N, dtype=np.int64)
    for t in range(1300):
        step_index = np.maximum(t - reset_at, 0)
        before = r.qvel.copy()
        due = r.push(step_index, dt)
        np.testing.assert_array_equal(due, (step_index > 0) & (step_index % 400 == 0))
        change = r.qvel - before
        assert np.all(np.linalg.norm(change[:, 0:2], axis=1) <= 1.0)
        assert np.all(change[~due] == 0) and np.all(change[:, 2:] == 0)
        assert np.all(np.linalg.norm(change[due, 0:2], axis=1) > 0)
        pushes += due
    expected = np.maximum(1299 - reset_at, 0) // 400
    np.testing.assert_array_equal(pushes, expected)


def test_restitution_mapping_is_monotone_and_keeps_the_stiffness() -> None:
    e = np.linspace(0.0, 1.0, 201)
    zeta = restitution_damping_ratio(e)
    assert np.all(np.diff(zeta) <= 0) and zeta[0] == pytest.approx(MAX_DAMPING_RATIO, abs=1e-3)
    assert zeta[-1] == MIN_DAMPING_RATIO
    # inverse of e = exp(-pi zeta / sqrt(1 - zeta^2)) inside the clip
    inner = (zeta > MIN_DAMPING_RATIO) & (e > 0)
    back = np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(back[inner], e[inner], rtol=1e-9)
    solref = restitution_to_solref(e, 0.02, 1.0)
    np.testing.assert_allclose(solref[:, 0] * solref[:, 1], 0.02)


def _drop(height: float, gated: bool) -> tuple[np.ndarray, np.ndarray]:
    """Drop 16 wheels with sampled restitutions from ``height`` [m]: (restitution, rebound/impact).

    Gated, the wheel's speed feeds ``gate_restitution`` before every step, as the env does.
    """
    bounce = mujoco.MjModel.from_xml_string(BOUNCE_XML.replace("0 0 0.5", f"0 0 {height}"))
    config = dataclasses.replace(
        RandomizationConfig.off(),
        enabled=True,
        restitution=True,
        bounce_threshold=0.5 if gated else None,
    )
    batch = mujoco.batch.Batch(bounce, 16, persistent=True)
    rng = np.random.default_rng(1)
    r = DomainRandomizer(config, bounce, batch, rng, SIM_DT, "ball", ("wheel",))
    r.sample()
    batch.reset()
    impact, rebound = np.zeros(16), np.zeros(16)
    for _ in range(250):
        r.gate_restitution(np.abs(r.qvel[:, 2:3]))
        batch.step()
        impact, rebound = np.minimum(impact, r.qvel[:, 2]), np.maximum(rebound, r.qvel[:, 2])
    return r.restitution, rebound / -impact


@pytest.mark.parametrize("gated", [False, True])
def test_higher_restitution_bounces_higher(gated: bool) -> None:
    # From 0.5 m the wheel lands at 3.1 m/s, above the 0.5 m/s gate: gated or not, it bounces.
    restitution, measured = _drop(0.5, gated)
    order = np.argsort(restitution)
    assert np.all(np.diff(measured[order]) > 0) and np.all(measured < 1.0)
    mid = (restitution > 0.3) & (restitution < 0.9)
    np.testing.assert_allclose(measured[mid], restitution[mid], atol=0.08)


def test_gated_restitution_leaves_slow_contacts_damped() -> None:
    # From 1 cm above touching the wheel lands at 0.44 m/s, under the gate: every restitution
    # rebounds like the nominal (critically damped) contact; ungated, the bouncy ones ring.
    _, gated = _drop(0.11, gated=True)
    restitution, ungated = _drop(0.11, gated=False)
    np.testing.assert_allclose(gated, gated[0], atol=1e-9)
    assert gated.max() < 0.15
    assert ungated[restitution > 0.5].min() > 0.4


def test_bad_bounce_threshold_names_the_field() -> None:
    with pytest.raises(InvalidValueError, match="bounce_threshold"):
        RandomizationConfig(bounce_threshold=-1.0)


def test_bad_airborne_gate_names_the_field_and_the_choices() -> None:
    with pytest.raises(InvalidValueError, match=r"airborne_gate.*'surface' or 'speed'"):
        RandomizationConfig(airborne_gate="normal")


def test_a_config_saved_before_the_airborne_gate_loads_with_the_old_gate() -> None:
    """A run directory from before the field existed resumes with the physics it trained on;
    a new config, and one saved with the field, keep what they say."""
    from learning.env_config import EnvConfig, env_config_from_dict, override_env_config

    saved = dataclasses.asdict(EnvConfig())
    assert env_config_from_dict(saved).randomization.airborne_gate == "surface"
    del saved["randomization"]["airborne_gate"]
    assert env_config_from_dict(saved).randomization.airborne_gate == "speed"
    changed = override_env_config(EnvConfig(), ["randomization.airborne_gate=speed"])
    assert changed.randomization.airborne_gate == "speed"
    with pytest.raises(InvalidValueError, match="--env"):
        override_env_config(EnvConfig(), ["randomization.airborne_gate=vertical"])


def test_same_seed_same_samples_and_delay_helper(model: mujoco.MjModel) -> None:
    a, b, c = _randomizer(model, seed=3), _randomizer(model, seed=3), _randomizer(model, seed=4)
    for r in (a, b, c):
        r.sample()
        r.sample(np.array([1, 5, 9]))
    for name in ("kp_factor", "default_offset", "delay_steps", "imu_rotation", "restitution"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))
    for field in FIELDS.values():
        np.testing.assert_array_equal(a.batch.expanded(field), b.batch.expanded(field))
    previous, current = np.zeros((N, 8)), np.ones((N, 8))
    for k in range(4):
        held = a.delayed(k, previous, current)[:, 0] == 0
        np.testing.assert_array_equal(held, k < a.delay_steps)
    v = np.tile([0.0, 0.0, -1.0], (N, 1))
    np.testing.assert_allclose(np.linalg.norm(a.imu(v), axis=1), 1.0)


def test_invalid_ranges_raise() -> None:
    with pytest.raises(InvalidValueError, match="friction_range"):
        RandomizationConfig(friction_range=(1.6, 0.2))
    with pytest.raises(InvalidValueError, match="restitution_range"):
        RandomizationConfig(restitution_range=(0.0, 1.5))
    with pytest.raises(InvalidValueError, match="com_shift"):
        RandomizationConfig(com_shift_range=((0.1, -0.1), (0, 0), (0, 0)))


def test_to_dict_logs_the_ranges_in_force(model: mujoco.MjModel) -> None:
    r = _randomizer(model, dataclasses.replace(RandomizationConfig(), friction=False))
    logged = r.to_dict()
    assert logged["payload_mass"] == (-0.5, 2.0) and logged["friction"] is None
    assert logged["com_shift"] == ((-0.03, 0.03), (-0.02, 0.02), (-0.03, 0.03))
    assert logged["step_delay_steps"] == (0, 4)
    assert logged["push_interval"] == 8.0 and logged["push_velocity"] == 1.0
    assert logged["restitution_damping_ratio"] == (MIN_DAMPING_RATIO, pytest.approx(1.0, abs=1e-3))


def test_hard_share_oversamples_the_slippery_bouncy_corner(model: mujoco.MjModel) -> None:
    base = _randomizer(model, seed=7)
    base.sample()
    plain = _randomizer(model, RandomizationConfig(hard_share=0.0), seed=7)
    plain.sample()
    np.testing.assert_array_equal(plain.friction, base.friction)  # share 0 draws nothing extra
    config = RandomizationConfig(hard_share=1.0, hard_restitution_range=(0.6, 1.0))
    every = _randomizer(model, config, seed=7)
    every.sample()
    assert np.all((every.friction >= 0.2) & (every.friction <= 0.5))
    assert np.all((every.restitution >= 0.6) & (every.restitution <= 1.0))
    wheels = [model.geom(g).id for g in WHEELS]
    np.testing.assert_array_equal(_fields(every, "geom_friction")[:, wheels[1], 0], every.friction)
    np.testing.assert_array_equal(every.payload, base.payload)  # other rows keep their draws
    half = _randomizer(model, RandomizationConfig(hard_share=0.5), seed=7)
    half.sample()
    outside = ~np.isclose(half.friction, base.friction)
    assert 0 < outside.sum() < N and np.all(half.friction[outside] <= 0.5)
    assert every.to_dict()["hard_restitution"] == (0.6, 1.0) and "hard_share" not in base.to_dict()
    off = RandomizationConfig(hard_share=1.0, friction=False)
    kept = _randomizer(model, off, seed=7)
    kept.sample()
    assert np.all(_fields(kept, "geom_friction")[:, wheels, 0] == model.geom_friction[wheels, 0])
    with pytest.raises(InvalidValueError, match="hard_share"):
        RandomizationConfig(hard_share=1.5)
    with pytest.raises(InvalidValueError, match="hard_restitution"):
        RandomizationConfig(hard_restitution_range=(0.5, 1.2))
