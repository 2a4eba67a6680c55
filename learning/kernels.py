"""Compiled (numba) loops for the env's per-step hot spots, each checked against its numpy twin.

Written as whole-batch numpy, the env's Python work is many small numpy calls per policy step,
whose call overhead rather than their arithmetic grows beside the physics (``ctbc bench env``
measures it). These kernels do the same arithmetic in one call per step. Each computes exactly
what its reference does, operation for operation and without fast-math, so results are bitwise
equal (tests/learning/test_terrain_batch.py, test_env.py); the numpy versions stay as the
readable definition and the reference. The reward terms' compiled pass is
:func:`learning.reward_terms.weighted_terms`, beside the terms' numpy definitions.

- :func:`terrain_heights`: :meth:`learning.terrain_batch.BatchTerrain.height_at` for the
  base, both wheels and the 77 height-scan points of :func:`learning.observations.scan_points`.
- :func:`closing_speed`: ``BatchTerrain.closing_speed``, how fast points close on their nearest
  terrain surface (the restitution gate's reading of a wheel in the air).
- :func:`read_state`: the kinematics and contact part of ``ClimbEnv._read_state``.
- :func:`fit_bounds`: ``BatchTerrain.refresh_bounds``, the collision bounds a reset refits.
- :func:`rotate_inverse`: ``env_state.quat_rotate_inverse`` of one vector (shared with the
  reward terms).

Compiled on first use and cached on disk next to this file (``cache=True``), so a process pays
the compile (a few seconds) once per installation.
"""

from __future__ import annotations

import numba
import numpy as np

# The kind codes of learning.terrain_batch (ALL_KINDS order), repeated here so this module
# imports nothing of the env; tests/learning/test_terrain_batch.py checks they agree.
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
            wx, wy = wheel_xy[i, side, 0], wheel_xy[i, side, 1]
            wheels[i, side] = _height(
                code, wx, wy, s0, h, w, g, gr, b, step_count, platform_length, half, ramp_length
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


@numba.njit(cache=True, nogil=True)
def rotate_inverse(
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
    ``sensordata`` (N, nsensordata)) at the env's addresses (``jq``/``jv`` the joints' qpos and
    dof addresses, LimX's 8 or the robot's layout's; ``wheel_body`` the wheel bodies;
    ``wheel_sensor``/``body_sensor`` the first index of each 3-vector contact force sensor) and
    fills the ``EnvState`` arrays named after its fields. ``after_step``: wheel velocity from the
    last policy step's wheel positions and the air-time bookkeeping (a step); otherwise zero
    velocity and air time (a reset).
    """
    for i in range(rows.shape[0]):
        e = rows[i]
        qw, ux, uy, uz = qpos[e, 3], qpos[e, 4], qpos[e, 5], qpos[e, 6]
        for c in range(3):
            base_pos[e, c] = qpos[e, c]
            base_ang_vel[e, c] = qvel[e, 3 + c]
        base_quat[e, 0], base_quat[e, 1], base_quat[e, 2], base_quat[e, 3] = qw, ux, uy, uz
        v = rotate_inverse(qw, ux, uy, uz, qvel[e, 0], qvel[e, 1], qvel[e, 2])
        base_lin_vel[e, 0], base_lin_vel[e, 1], base_lin_vel[e, 2] = v
        g = rotate_inverse(qw, ux, uy, uz, 0.0, 0.0, -1.0)
        projected_gravity[e, 0], projected_gravity[e, 1], projected_gravity[e, 2] = g
        for j in range(jq.shape[0]):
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
