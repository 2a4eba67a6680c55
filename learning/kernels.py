"""Compiled (numba) loops for the env's per-step hot spots, each checked against its numpy twin.

The env's Python work is a few thousand small numpy calls per policy step; at 256 envs their
call overhead, not their arithmetic, is what sits beside the physics (docs/EXPERIMENTS.md,
``ctbc bench env``). These kernels do the same arithmetic in one call per step. Each computes
exactly what its reference does, operation for operation and without fast-math, so results are
bitwise equal except where noted (tests/learning/test_terrain_batch.py, test_rewards.py,
test_env.py); the numpy versions stay as the readable definition and the reference.

- :func:`terrain_heights`: :meth:`learning.terrain_batch.BatchTerrain.height_at` for the
  base, both wheels and the 77 height-scan points of :func:`learning.observations.scan_points`.
- :func:`reward_terms`: every term of :data:`learning.rewards.REWARD_TERMS`, weighted and
  summed (equal to rounding: numba's ``exp`` differs from numpy's in the last bit now and then).
- :func:`closing_speed`: ``BatchTerrain.closing_speed``, how fast points close on their nearest
  terrain surface (the restitution gate's reading of a wheel in the air).
- :func:`read_state`: the kinematics and contact part of ``ClimbEnv._read_state``.
- :func:`fit_bounds`: ``BatchTerrain.refresh_bounds``, the collision bounds a reset refits.

Compiled on first use and cached on disk next to this file (``cache=True``), so a process pays
the compile (a few seconds) once per installation.
"""

from __future__ import annotations

import numba
import numpy as np

# The kind codes of learning.terrain_batch (ALL_KINDS order), repeated here so this module
# imports nothing of the env; test_kernels checks they agree.
STAIRS, SLOPE, DISCRETE, FLAT, OPEN_STAIRS, HOLE = range(6)


@numba.njit(cache=True, nogil=True)
def _clip(v: float, lo: float, hi: float) -> float:
    # np.clip's order: max with lo, then min with hi.
    return min(max(v, lo), hi)


@numba.njit(cache=True, nogil=True)
def _height(
    code: int,
    x: float,
    y: float,
    start: float,
    h: float,
    w: float,
    gap: float,
    grade: float,
    boxes: np.ndarray,
    step_count: int,
    platform_length: float,
    half_width: float,
    ramp_length: float,
) -> float:
    """One point's height, as BatchTerrain's ``_stairs_z`` / ``_slope_z`` / ... compute it."""
    if code == STAIRS:
        end = start + (step_count - 1) * w + platform_length
        level = _clip(np.floor((x - start) / w) + 1.0, 0.0, step_count)
        if x >= start and x <= end and abs(y) <= half_width:
            return level * h
        return 0.0
    if code == OPEN_STAIRS:
        last = step_count - 1
        k = np.floor((x - start) / w)
        kc = _clip(k, 0.0, last)
        back = start + kc * w + (platform_length if kc == last else w - gap)
        if k >= 0 and x <= back and abs(y) <= half_width:
            return (kc + 1.0) * h
        return 0.0
    if code == SLOPE:
        top = ramp_length * grade
        ramp = _clip((x - start) / ramp_length, 0.0, 1.0) * top
        end = start + ramp_length + platform_length
        if x >= start and x <= end and abs(y) <= half_width:
            return ramp
        return 0.0
    if code == DISCRETE or code == HOLE:
        best = -np.inf
        for j in range(boxes.shape[0]):
            hit = x >= boxes[j, 0] and x <= boxes[j, 1] and y >= boxes[j, 2] and y <= boxes[j, 3]
            value = boxes[j, 4] if hit else 0.0
            if value > best:
                best = value
        return best
    return 0.0


@numba.njit(cache=True, nogil=True)
def terrain_heights(
    rows: np.ndarray,
    kind: np.ndarray,
    start: np.ndarray,
    height: np.ndarray,
    tread: np.ndarray,
    gap: np.ndarray,
    grade: np.ndarray,
    boxes: np.ndarray,
    base_xy: np.ndarray,
    wheel_xy: np.ndarray,
    cos_yaw: np.ndarray,
    sin_yaw: np.ndarray,
    grid_x: np.ndarray,
    grid_y: np.ndarray,
    step_count: int,
    platform_length: float,
    width: float,
    ramp_length: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Terrain heights under the base, the wheels and the scan points of envs ``rows``.

    Args:
        rows: (k,) env indices into the per-env terrain arrays.
        kind: (N,) kind codes (``ALL_KINDS`` order).
        start: (N,) first riser / ramp / slab x [m].
        height: (N,) riser or slab rise [m].
        tread: (N,) riser to riser [m].
        gap: (N,) open stairs' gaps [m].
        grade: (N,) ramp grades.
        boxes: (N, B, 5) obstacle boxes as x0, x1, y0, y1, top [m].
        base_xy: (k, 2) base x, y [m].
        wheel_xy: (k, 2, 2) wheel centres' x, y [m].
        cos_yaw: (k,) cosine of the base yaw (the scan grid turns with it).
        sin_yaw: (k,) its sine.
        grid_x: (P,) scan grid x in the yaw frame [m] (``observations.GRID_X``).
        grid_y: (P,) scan grid y [m].
        step_count: Risers per staircase (``TerrainConfig``).
        platform_length: Top platform length [m].
        width: Staircase and ramp width [m].
        ramp_length: Horizontal ramp length [m].

    Returns:
        base (k,), wheels (k, 2), scan (k, P) [m]; the scan points are at
        ``base + R(yaw) (grid_x, grid_y)`` as :func:`learning.observations.scan_points`.
    """
    k, p = rows.shape[0], grid_x.shape[0]
    base = np.empty(k)
    wheels = np.empty((k, 2))
    scan = np.empty((k, p))
    half = width / 2
    for i in range(k):
        e = rows[i]
        code, s0, h, w, g, gr = kind[e], start[e], height[e], tread[e], gap[e], grade[e]
        if code == FLAT:
            base[i] = 0.0
            wheels[i, 0] = 0.0
            wheels[i, 1] = 0.0
            scan[i, :] = 0.0
            continue
        b = boxes[e]
        bx, by = base_xy[i, 0], base_xy[i, 1]
        base[i] = _height(
            code, bx, by, s0, h, w, g, gr, b, step_count, platform_length, half, ramp_length
        )
        for side in range(2):
            wheels[i, side] = _height(
                code,
                wheel_xy[i, side, 0],
                wheel_xy[i, side, 1],
                s0,
                h,
                w,
                g,
                gr,
                b,
                step_count,
                platform_length,
                half,
                ramp_length,
            )
        c, s = cos_yaw[i], sin_yaw[i]
        for j in range(p):
            px = bx + c * grid_x[j] - s * grid_y[j]
            py = by + s * grid_x[j] + c * grid_y[j]
            scan[i, j] = _height(
                code, px, py, s0, h, w, g, gr, b, step_count, platform_length, half, ramp_length
            )
    return base, wheels, scan


@numba.njit(cache=True, nogil=True)
def closing_speed(
    env: np.ndarray,
    centre: np.ndarray,
    vel: np.ndarray,
    kind: np.ndarray,
    start: np.ndarray,
    height: np.ndarray,
    tread: np.ndarray,
    gap: np.ndarray,
    grade: np.ndarray,
    boxes: np.ndarray,
    offsets: np.ndarray,
    step_count: int,
    platform_length: float,
    width: float,
    ramp_length: float,
) -> np.ndarray:
    """Closing speed of points on their nearest terrain surface (k,) [m/s].

    ``BatchTerrain._closing_speed_reference``, one point at a time: ``centre`` and ``vel``
    (k, 3) are the points and their velocities, ``env`` (k,) their envs, ``offsets`` the x
    offsets of the terrain columns read; the per-env terrain arrays as :func:`terrain_heights`.
    """
    k = env.shape[0]
    out = np.empty(k)
    half = width / 2
    for i in range(k):
        e = env[i]
        code = kind[e]
        cx, cy, cz = centre[i, 0], centre[i, 1], centre[i, 2]
        best, nx, nz = np.inf, 0.0, 0.0
        for j in range(offsets.shape[0]):
            x = cx + offsets[j]
            z = 0.0
            if code != FLAT:
                z = _height(
                    code,
                    x,
                    cy,
                    start[e],
                    height[e],
                    tread[e],
                    gap[e],
                    grade[e],
                    boxes[e],
                    step_count,
                    platform_length,
                    half,
                    ramp_length,
                )
            dz = cz - min(z, cz)
            dx = cx - x
            d2 = dx**2 + dz**2
            if d2 < best:
                best, nx, nz = d2, dx, dz
        norm = np.sqrt(nx * nx + nz * nz)
        if norm > 1e-9:
            out[i] = max(-(vel[i, 0] * nx + vel[i, 2] * nz) / norm, 0.0)
        else:
            out[i] = np.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
    return out


#: Terms of :data:`learning.rewards.REWARD_TERMS` in their order, as :func:`reward_terms`
#: computes them (test_rewards checks the two lists are the same).
REWARD_TERM_ORDER = (
    "lin_vel_tracking_x",
    "lin_vel_tracking_y",
    "lin_vel_tracking_x_pb",
    "lin_vel_tracking_y_pb",
    "ang_vel_tracking",
    "ang_vel_tracking_pb",
    "tracking_target_pos",
    "feet_air_time",
    "feet_contact_number",
    "feet_clearance",
    "nominal_foot_position",
    "default_pose",
    "feet_distance",
    "wheel_zero_velocity",
    "same_foot_x_position",
    "base_height",
    "orientation",
    "wheel_spin",
    "opposite_base_vel",
    "opposite_wheel_vel",
    "lin_vel_z",
    "ang_vel_xy",
    "torques",
    "dof_acc",
    "dof_vel",
    "action_rate",
    "action_smooth",
    "collision",
    "feet_contact_forces",
    "dof_pos_limits",
    "landing_speed",
)
#: Columns of :func:`reward_terms`' output (a compile-time constant for numba).
N_TERMS = len(REWARD_TERM_ORDER)
#: The entries of :func:`reward_terms`' ``params`` vector, in order.
REWARD_PARAMS = (
    "tracking_sharpness",
    "yaw_tracking_sharpness",
    "nominal_foot_sigma_z",
    "nominal_foot_sigma_v",
    "nominal_foot_z",  # NaN: -(base_height_target - wheel_radius)
    "feet_distance_min",
    "feet_distance_max",
    "base_height_target",
    "feet_contact_force_max",
    "feet_clearance_min",
    "feet_clearance_max",
    "target_pos_sharpness",
    "target_pos_slope",
    "air_time_cap",
    "contact_mismatch_penalty",
    "wheel_spin_ratio",
    "wheel_spin_margin",
    "collision_force",
)
_LEG = (0, 1, 2, 4, 5, 6)  # env_state.LEG_INDEX
_WHEEL = (3, 7)  # env_state.WHEEL_INDEX
_HIP_KNEE = ((1, 2), (5, 6))  # env_state.HIP_KNEE_INDEX


@numba.njit(cache=True, nogil=True)
def _rotate_inverse(
    qw: float, ux: float, uy: float, uz: float, v0: float, v1: float, v2: float
) -> tuple[float, float, float]:
    """``env_state.quat_rotate_inverse`` for one quaternion and vector, operation for operation."""
    t0 = 2.0 * (uy * v2 - uz * v1)
    t1 = 2.0 * (uz * v0 - ux * v2)
    t2 = 2.0 * (ux * v1 - uy * v0)
    return (
        v0 - qw * t0 + (uy * t2 - uz * t1),
        v1 - qw * t1 + (uz * t0 - ux * t2),
        v2 - qw * t2 + (ux * t1 - uy * t0),
    )


@numba.njit(cache=True, nogil=True)
def _sign(v: float) -> float:
    if v > 0:
        return 1.0
    if v < 0:
        return -1.0
    return v  # 0 (and NaN) as np.sign


@numba.njit(cache=True, nogil=True)
def reward_terms(
    base_pos: np.ndarray,
    base_quat: np.ndarray,
    base_lin_vel: np.ndarray,
    base_ang_vel: np.ndarray,
    projected_gravity: np.ndarray,
    base_height: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    tau: np.ndarray,
    default_q: np.ndarray,
    actions: np.ndarray,
    last_actions: np.ndarray,
    last_last_actions: np.ndarray,
    instruction_targets: np.ndarray,
    commands: np.ndarray,
    wheel_pos: np.ndarray,
    wheel_vel: np.ndarray,
    wheel_force: np.ndarray,
    wheel_contact: np.ndarray,
    air_time: np.ndarray,
    first_contact: np.ndarray,
    wheel_clearance: np.ndarray,
    lifting: np.ndarray,
    lift_active: np.ndarray,
    penalised_contact: np.ndarray,
    wheel_radius: np.ndarray,
    potential: np.ndarray,
    potential_prev: np.ndarray,
    dt: float,
    params: np.ndarray,
    leg_lower: np.ndarray,
    leg_upper: np.ndarray,
    soft_limit: float,
    weights: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every reward term of an ``EnvState``'s arrays, weighted, and their total, in one pass.

    The fields are ``EnvState``'s (see there for shapes and units); ``params`` holds
    :data:`REWARD_PARAMS` in order, ``weights`` the (penalty-scaled) weights in
    :data:`REWARD_TERM_ORDER`. The formulas are :data:`learning.rewards.REWARD_TERMS`', term
    for term; the results agree with them to rounding (``exp`` may differ from numpy's in the
    last bit; tests/learning/test_rewards.py).

    Returns:
        ``(weighted, total)``: (N, N_TERMS) weight x term, and (N,) their sum taken left to right
        (as ``sum(terms.values())``).
    """
    n = q.shape[0]
    out = np.empty((n, N_TERMS))
    total = np.empty(n)
    sharp, yaw_sharp, sig_z, sig_v, foot_z = params[0], params[1], params[2], params[3], params[4]
    d_min, d_max, h_target, f_max = params[5], params[6], params[7], params[8]
    c_min, c_max, tp_sharp, tp_slope = params[9], params[10], params[11], params[12]
    air_cap, mismatch, spin_ratio, spin_margin, col_force = (
        params[13],
        params[14],
        params[15],
        params[16],
        params[17],
    )
    feet = np.empty((2, 3))
    for i in range(n):
        t = out[i]
        ex = commands[i, 0] - base_lin_vel[i, 0]
        ey = commands[i, 1] - base_lin_vel[i, 1]
        ew = commands[i, 2] - base_ang_vel[i, 2]
        t[0] = np.exp(-sharp * ex**2)
        t[1] = np.exp(-sharp * ey**2)
        t[2] = (potential[i, 0] - potential_prev[i, 0]) / dt
        t[3] = (potential[i, 1] - potential_prev[i, 1]) / dt
        t[4] = np.exp(-yaw_sharp * abs(ew))
        t[5] = (potential[i, 2] - potential_prev[i, 2]) / dt
        # tracking_target_pos
        active = 1.0 if lift_active[i] else 0.0
        sq = 0.0
        any_lift = False
        for side in range(2):
            lift = 1.0 if lifting[i, side] else 0.0
            any_lift = any_lift or lifting[i, side]
            for j in range(2):
                err = (q[i, _HIP_KNEE[side][j]] - instruction_targets[i, side, j]) * lift
                sq += err**2
        e = np.sqrt(sq)
        gate = 1.0 if (lift_active[i] and any_lift) else 0.0
        t[6] = gate * (np.exp(-tp_sharp * e) - tp_slope * e)
        air = 0.0
        number = 0.0
        clear = 0.0
        zero_vel = 0.0
        spin = 0.0
        opposite_wheel = 0.0
        fz = 0.0
        landing = 0.0
        cmd_sign = _sign(commands[i, 0])
        for w in range(2):
            touched = 1.0 if first_contact[i, w] else 0.0
            air += min(air_time[i, w], air_cap) * touched
            number += 1.0 if wheel_contact[i, w] == (not lifting[i, w]) else -mismatch
            h = wheel_clearance[i, w]
            if lifting[i, w] and h > c_min and h < c_max:
                clear += 1.0
            wheel_speed = qd[i, _WHEEL[w]]
            zero_vel += (1.0 if lifting[i, w] else 0.0) * wheel_speed**2
            rim = abs(wheel_radius[i] * wheel_speed)
            vx, vy, vz = wheel_vel[i, w, 0], wheel_vel[i, w, 1], wheel_vel[i, w, 2]
            slip = spin_ratio * rim - np.sqrt(vx * vx + vy * vy + vz * vz) - spin_margin
            spin += max(0.0, slip)
            opposite_wheel += max(0.0, -cmd_sign * wheel_speed)
            fz += wheel_force[i, w, 2]
            if first_contact[i, w]:
                landing += max(0.0, -wheel_vel[i, w, 2])
            # Wheel centre in the base frame (env_state.quat_rotate_inverse).
            feet[w, 0], feet[w, 1], feet[w, 2] = _rotate_inverse(
                base_quat[i, 0],
                base_quat[i, 1],
                base_quat[i, 2],
                base_quat[i, 3],
                wheel_pos[i, w, 0] - base_pos[i, 0],
                wheel_pos[i, w, 1] - base_pos[i, 1],
                wheel_pos[i, w, 2] - base_pos[i, 2],
            )
        t[7] = active * air
        t[8] = active * number
        t[9] = active * clear
        z_nom = -(h_target - wheel_radius[i]) if np.isnan(foot_z) else foot_z
        speed = (commands[i, 0] ** 2 + commands[i, 1] ** 2 + commands[i, 2] ** 2) / sig_v**2
        nominal = 0.0
        for w in range(2):
            dz = feet[w, 2] - z_nom
            nominal += np.exp(-(dz**2 / sig_z**2 + speed))
        t[10] = nominal / 2
        pose = 0.0
        limits = 0.0
        for k in range(6):
            j = _LEG[k]
            pose += abs(q[i, j] - default_q[i, j])
            mid = (leg_lower[k] + leg_upper[k]) / 2
            half = (leg_upper[k] - leg_lower[k]) / 2 * soft_limit
            limits += max(0.0, (mid - half) - q[i, j]) + max(0.0, q[i, j] - (mid + half))
        t[11] = pose
        d = feet[0, 1] - feet[1, 1]
        t[12] = max(0.0, d_min - d) + max(0.0, d - d_max)
        t[13] = np.exp(-zero_vel)
        t[14] = abs(feet[0, 0] - feet[1, 0])
        t[15] = abs(base_height[i] - h_target)
        t[16] = projected_gravity[i, 0] ** 2 + projected_gravity[i, 1] ** 2
        t[17] = spin
        t[18] = max(0.0, -cmd_sign * base_lin_vel[i, 0])
        t[19] = opposite_wheel
        t[20] = base_lin_vel[i, 2] ** 2
        t[21] = base_ang_vel[i, 0] ** 2 + base_ang_vel[i, 1] ** 2
        torques = 0.0
        acc = 0.0
        vel = 0.0
        rate = 0.0
        smooth = 0.0
        for j in range(8):
            torques += tau[i, j] ** 2
            acc += qdd[i, j] ** 2
            vel += qd[i, j] ** 2
            rate += (actions[i, j] - last_actions[i, j]) ** 2
            smooth += (actions[i, j] - 2 * last_actions[i, j] + last_last_actions[i, j]) ** 2
        t[22] = torques
        t[23] = acc
        t[24] = vel
        t[25] = rate
        t[26] = smooth
        collisions = 0.0
        for b in range(penalised_contact.shape[1]):
            if penalised_contact[i, b] > col_force:
                collisions += 1.0
        t[27] = collisions
        t[28] = max(0.0, fz / 2 - f_max)
        t[29] = limits
        t[30] = landing
        acc_total = 0.0
        for k in range(N_TERMS):
            t[k] = weights[k] * t[k]
            acc_total += t[k]
        total[i] = acc_total
    return out, total


@numba.njit(cache=True, nogil=True)
def read_state(
    rows: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    xpos: np.ndarray,
    sensordata: np.ndarray,
    jq: np.ndarray,
    jv: np.ndarray,
    wheel_body: np.ndarray,
    wheel_sensor: np.ndarray,
    body_sensor: np.ndarray,
    dt: float,
    after_step: bool,
    base_pos: np.ndarray,
    base_quat: np.ndarray,
    base_lin_vel: np.ndarray,
    base_ang_vel: np.ndarray,
    projected_gravity: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    wheel_pos: np.ndarray,
    wheel_vel: np.ndarray,
    wheel_force: np.ndarray,
    wheel_contact: np.ndarray,
    first_contact: np.ndarray,
    air_time: np.ndarray,
    penalised_contact: np.ndarray,
) -> None:
    """The kinematic part of ``ClimbEnv._read_state`` for envs ``rows``, written in place.

    Reads the live MuJoCo views (``qpos`` (N, nq), ``qvel`` (N, nv), ``xpos`` (N, nbody, 3),
    ``sensordata`` (N, nsensordata)) at the env's addresses (``jq``/``jv`` the 8 joints' qpos and
    dof addresses, ``wheel_body`` the wheel bodies, ``wheel_sensor``/``body_sensor`` the first
    index of each 3-vector contact force sensor) and fills the ``EnvState`` arrays named after
    its fields. ``after_step``: wheel velocity from the last policy step's wheel positions and the
    air-time bookkeeping (a step); otherwise zero velocity and air time (a reset).
    """
    for i in range(rows.shape[0]):
        e = rows[i]
        qw, ux, uy, uz = qpos[e, 3], qpos[e, 4], qpos[e, 5], qpos[e, 6]
        for c in range(3):
            base_pos[e, c] = qpos[e, c]
            base_ang_vel[e, c] = qvel[e, 3 + c]
        base_quat[e, 0], base_quat[e, 1], base_quat[e, 2], base_quat[e, 3] = qw, ux, uy, uz
        v = _rotate_inverse(qw, ux, uy, uz, qvel[e, 0], qvel[e, 1], qvel[e, 2])
        base_lin_vel[e, 0], base_lin_vel[e, 1], base_lin_vel[e, 2] = v
        g = _rotate_inverse(qw, ux, uy, uz, 0.0, 0.0, -1.0)
        projected_gravity[e, 0], projected_gravity[e, 1], projected_gravity[e, 2] = g
        for j in range(8):
            q[e, j] = qpos[e, jq[j]]
            qd[e, j] = qvel[e, jv[j]]
        for w in range(2):
            for c in range(3):
                p = xpos[e, wheel_body[w], c]
                wheel_vel[e, w, c] = (p - wheel_pos[e, w, c]) / dt if after_step else 0.0
                wheel_pos[e, w, c] = p
            fx = sensordata[e, wheel_sensor[w]]
            fy = sensordata[e, wheel_sensor[w] + 1]
            fz = sensordata[e, wheel_sensor[w] + 2]
            wheel_force[e, w, 0], wheel_force[e, w, 1], wheel_force[e, w, 2] = fx, fy, fz
            contact = np.sqrt(fx * fx + fy * fy + fz * fz) > 1.0
            if after_step:
                # air_time keeps the finished air phase on the touchdown step (the feet-air-time
                # reward reads it); the env zeroes it after the rewards.
                first_contact[e, w] = contact and air_time[e, w] > 0
                if not contact:
                    air_time[e, w] = air_time[e, w] + dt
            else:
                first_contact[e, w] = False
                air_time[e, w] = 0.0
            wheel_contact[e, w] = contact
        for b in range(body_sensor.shape[0]):
            a = body_sensor[b]
            fx, fy, fz = sensordata[e, a], sensordata[e, a + 1], sensordata[e, a + 2]
            penalised_contact[e, b] = np.sqrt(fx * fx + fy * fy + fz * fz)


@numba.njit(cache=True, nogil=True)
def _minimum(a: float, b: float) -> float:
    """np.minimum: NaN if either is NaN."""
    if a != a or b != b:
        return np.nan
    return a if a <= b else b


@numba.njit(cache=True, nogil=True)
def _maximum(a: float, b: float) -> float:
    """np.maximum: NaN if either is NaN."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@numba.njit(cache=True, nogil=True)
def fit_bounds(
    rows: np.ndarray,
    geom_pos: np.ndarray,
    geom_size: np.ndarray,
    geom_quat: np.ndarray,
    leaves: np.ndarray,
    leaf_geoms: np.ndarray,
    inner: np.ndarray,
    children: np.ndarray,
    pad: float,
    bvh_aabb: np.ndarray,
) -> None:
    """``BatchTerrain.refresh_bounds`` for envs ``rows``: box leaves, then unions, in place.

    Args:
        rows: (k,) env indices.
        geom_pos: (N, ngeom, 3) per-simulation geom positions [m].
        geom_size: (N, ngeom, 3) box half sizes [m].
        geom_quat: (N, ngeom, 4) orientations (w, x, y, z).
        leaves: (L,) bounding-volume nodes of the terrain boxes.
        leaf_geoms: (L,) their geoms.
        inner: (M,) inner nodes, deepest first (a node after its children).
        children: (M, 2) their children.
        pad: Slack added to every box's half extent [m].
        bvh_aabb: (N, nbvh, 6) centre and half extent per node, written.
    """
    for i in range(rows.shape[0]):
        e = rows[i]
        for n in range(leaves.shape[0]):
            g = leaf_geoms[n]
            qw, qx = geom_quat[e, g, 0], geom_quat[e, g, 1]
            qy, qz = geom_quat[e, g, 2], geom_quat[e, g, 3]
            norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            w, x, y, z = qw / norm, qx / norm, qy / norm, qz / norm
            r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
            r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
            r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
            sx, sy, sz = geom_size[e, g, 0], geom_size[e, g, 1], geom_size[e, g, 2]
            node = leaves[n]
            for c in range(3):
                bvh_aabb[e, node, c] = geom_pos[e, g, c]
            bvh_aabb[e, node, 3] = abs(r00) * sx + abs(r01) * sy + abs(r02) * sz + pad
            bvh_aabb[e, node, 4] = abs(r10) * sx + abs(r11) * sy + abs(r12) * sz + pad
            bvh_aabb[e, node, 5] = abs(r20) * sx + abs(r21) * sy + abs(r22) * sz + pad
        for m in range(inner.shape[0]):
            a, b, node = children[m, 0], children[m, 1], inner[m]
            for c in range(3):
                lo = _minimum(
                    bvh_aabb[e, a, c] - bvh_aabb[e, a, 3 + c],
                    bvh_aabb[e, b, c] - bvh_aabb[e, b, 3 + c],
                )
                hi = _maximum(
                    bvh_aabb[e, a, c] + bvh_aabb[e, a, 3 + c],
                    bvh_aabb[e, b, c] + bvh_aabb[e, b, 3 + c],
                )
                bvh_aabb[e, node, c] = (lo + hi) / 2
                bvh_aabb[e, node, 3 + c] = (hi - lo) / 2
