from typing import Any

import numpy as np
import pytest

from controllers.cosine import cosine_hip_knee
from controllers.limit_projection import (
    LimitProjector,
    ProjectionProblem,
    ProjectionResult,
    build_projection_problem,
    max_reachable_displacement,
    project_onto_limits,
)
from models.errors import InvalidValueError, SolverError

TOL = 1e-6
DT = 0.02
# An R0-like leg: a 2 rad/s knee (paper), a 15 rad/s hip (Tron1), Tron1's hip range and its
# knee range mirrored so that the default knee sign (-1) folds the knee inside it.
LEG: dict[str, Any] = {
    "position_lower": [-1.012, -1.361],
    "position_upper": [1.396, 0.873],
    "velocity_limit": [15.0, 2.0],
    "acceleration_limit": [200.0, 30.0],
}


def cosine_reference(amplitude=0.25, t0=-0.3, t1=1.1, dt=DT, shift=0.0):
    """The paper's lift (hip A, knee 2A, T = 0.6 s) padded with rest: (N, 2)."""
    t = np.arange(t0, t1 + 1e-9, dt)
    hk = cosine_hip_knee(t - shift, amplitude)
    return np.stack([hk.hip, hk.knee], axis=1)


def assert_feasible(result: ProjectionResult, start=None, end=None, rest=True, tol=TOL):
    """Re-check every constraint from the positions alone, independent of the QP matrices."""
    p = result.problem
    q = result.positions
    n_knots, n_joints = q.shape
    lower = p.l[p.layout.position_rows].reshape(n_knots, n_joints)
    upper = p.u[p.layout.position_rows].reshape(n_knots, n_joints)
    assert np.all(q >= lower - tol) and np.all(q <= upper + tol)
    vel = np.diff(q, axis=0) / p.dt
    acc = np.diff(q, n=2, axis=0) / p.dt**2
    np.testing.assert_allclose(result.velocities, vel, atol=1e-12)
    np.testing.assert_allclose(result.accelerations, acc, atol=1e-9)
    v_max = p.u[p.layout.velocity_rows].reshape(n_knots - 1, n_joints)[1]
    a_max = p.u[p.layout.acceleration_rows].reshape(n_knots - 2, n_joints)[0]
    assert np.all(np.abs(vel) <= v_max + tol)
    assert np.all(np.abs(acc) <= a_max * (1 + tol) + tol)
    start = p.reference[0] if start is None else start
    end = p.reference[-1] if end is None else end
    np.testing.assert_allclose(q[0], start, atol=tol)
    np.testing.assert_allclose(q[-1], end, atol=tol)
    if rest:
        np.testing.assert_allclose(vel[[0, -1]], 0.0, atol=tol)


def test_paper_cosine_projected_onto_a_2_rad_per_s_knee():
    reference = cosine_reference()  # 71 knots: 0.3 s of rest, the 0.6 s lift, 0.5 s of rest
    ref_speed = np.abs(np.diff(reference, axis=0)).max(axis=0) / DT
    assert ref_speed[1] > 5.0  # the knee's 1.0 rad peak at T = 0.6 s runs at 5.2 rad/s
    result = project_onto_limits(reference, DT, **LEG)
    assert result.success and result.status == "solved"
    assert_feasible(result)
    assert np.abs(result.velocities[:, 1]).max() <= 2.0 + TOL
    assert np.abs(result.accelerations[:, 1]).max() <= 30.0 + TOL
    # The QP is separable per joint and the hip's reference (2.6 rad/s, 27 rad/s^2) is within
    # its limits, so the hip stays on its reference: the 1:2 coordination is not kept.
    np.testing.assert_allclose(result.positions[:, 0], reference[:, 0], atol=1e-7)
    # The projected knee still lifts: it starts folding before the trigger time and keeps most
    # of the stroke.
    assert result.positions[:, 1].min() < -0.6
    assert result.max_change > 0.1


def test_custom_boundary_conditions():
    reference = cosine_reference()
    start, end = np.array([0.1, -0.1]), np.array([0.2, 0.0])
    result = project_onto_limits(reference, DT, start=start, end=end, **LEG)
    assert_feasible(result, start=start, end=end)


def test_no_rest_at_ends_lets_the_ends_move():
    t = np.linspace(0.0, 1.0, 26)
    reference = np.stack([t, -t], axis=1)  # 1 rad/s ramps, moving at both ends
    result = project_onto_limits(reference, 0.04, velocity_limit=2.0, rest_at_ends=False)
    np.testing.assert_allclose(result.positions, reference, atol=1e-8)
    assert_feasible(result, rest=False)
    with_rest = project_onto_limits(reference, 0.04, velocity_limit=2.0)
    assert_feasible(with_rest)
    assert with_rest.max_change > 1e-3


def test_kkt_conditions_from_osqp_duals():
    result = project_onto_limits(cosine_reference(), DT, **LEG)
    p, x, y = result.problem, result.x, result.y
    # Stationarity: P x + q + A' y = 0.
    stationarity = p.P @ x + p.q + p.A.T @ y
    assert np.abs(stationarity).max() < 1e-8
    # Primal feasibility: l <= A x <= u.
    ax = p.A @ x
    assert np.all(ax >= p.l - TOL) and np.all(ax <= p.u + TOL)
    # Dual feasibility and complementarity: y_i > 0 only on an active upper bound, y_i < 0 only
    # on an active lower bound; y_i (u_i - A_i x) = 0 and y_i (l_i - A_i x) = 0.
    upper = y > 0
    lower = y < 0
    assert np.all(np.isfinite(p.u[upper])) and np.all(np.isfinite(p.l[lower]))
    slack_u = np.abs(y[upper] * (p.u[upper] - ax[upper]))
    slack_l = np.abs(y[lower] * (p.l[lower] - ax[lower]))
    assert max(slack_u.max(initial=0.0), slack_l.max(initial=0.0)) < 1e-8
    assert (np.abs(y) > 1e-6).sum() > 10  # the knee limit really binds
    assert result.dual_residual < 1e-8
    assert result.primal_residual < TOL
    assert result.duality_gap < 1e-7


def test_a_reference_within_limits_is_returned_unchanged():
    t = np.linspace(0.0, 1.0, 49)
    # 0.6 rad/s and 8 rad/s^2 at most; a knot of rest before and after, because "at rest"
    # means a zero first and last forward difference.
    bump = np.pad(0.2 * np.sin(np.pi * t) ** 4, 1)
    reference = np.stack([bump, -0.5 * bump], axis=1)
    result = project_onto_limits(reference, 0.02, **LEG)
    np.testing.assert_allclose(result.positions, reference, atol=1e-9)
    assert result.max_change < 1e-9
    assert result.cost < 1e-16


def test_only_position_limits_is_a_clip():
    # With no velocity/acceleration limits the QP is separable per knot: the projection onto
    # [lo, hi] is the elementwise clip, whatever the (positive) weights.
    rng = np.random.default_rng(3)
    reference = rng.uniform(-2.0, 2.0, size=(20, 3))
    reference[0] = reference[-1] = 0.0
    weights = rng.uniform(0.1, 10.0, size=(20, 3))
    lo, hi = np.array([-1.0, -0.5, -1.5]), np.array([1.0, 0.7, 0.2])
    result = project_onto_limits(
        reference, 0.05, position_lower=lo, position_upper=hi, weights=weights, rest_at_ends=False
    )
    np.testing.assert_allclose(result.positions, np.clip(reference, lo, hi), atol=1e-8)


@pytest.mark.parametrize("plugin", ["qpoases", "highs"])
def test_matches_a_second_solver(plugin):
    ca = pytest.importorskip("casadi")
    rng = np.random.default_rng(7)
    n_knots, n_joints, dt = 14, 2, 0.05
    reference = np.cumsum(rng.normal(scale=0.3, size=(n_knots, n_joints)), axis=0)
    problem = build_projection_problem(
        reference,
        dt,
        position_lower=[-0.5, -1.0],
        position_upper=[0.8, 1.0],
        velocity_limit=[3.0, 4.0],
        acceleration_limit=[40.0, 60.0],
        start=[0.0, 0.0],
        end=[0.1, -0.2],
        weights=rng.uniform(0.5, 2.0, size=(n_knots, n_joints)),
    )
    result = LimitProjector().solve(problem)
    h, a = ca.DM(problem.P.toarray()), ca.DM(problem.A.toarray())
    opts = {"printLevel": "none"} if plugin == "qpoases" else {"highs": {"output_flag": False}}
    solver = ca.conic("projection", plugin, {"h": h.sparsity(), "a": a.sparsity()}, opts)
    other = solver(h=h, g=problem.q, a=a, lba=problem.l, uba=problem.u)
    assert solver.stats()["success"]
    np.testing.assert_allclose(result.x, np.asarray(other["x"]).ravel(), atol=1e-5)
    assert (np.abs(result.y) > 1e-6).sum() > 0  # some limit is active, so the check means something


def test_warm_start_reduces_iterations_on_a_perturbed_resolve():
    projector = LimitProjector()
    first = projector.project(cosine_reference(0.25), DT, **LEG)
    assert not first.warm_started
    perturbed = cosine_reference(0.2501)
    warm = projector.project(perturbed, DT, **LEG)
    cold = LimitProjector().project(perturbed, DT, **LEG)
    assert warm.warm_started and not cold.warm_started
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.positions, cold.positions, atol=1e-6)
    assert_feasible(warm)


def test_same_structure_new_dt_and_weights_updates_the_matrices():
    projector = LimitProjector()
    reference = cosine_reference(t0=-0.2, t1=1.0)
    projector.project(reference, DT, **LEG)
    weights = np.ones_like(reference)
    weights[:, 1] = 3.0
    weights[30:40] = 10.0
    warm = projector.project(reference, 0.025, weights=weights, **LEG)
    cold = LimitProjector().project(reference, 0.025, weights=weights, **LEG)
    assert warm.warm_started
    np.testing.assert_allclose(warm.positions, cold.positions, atol=1e-6)
    assert_feasible(warm)


def test_solve_without_warm_start_is_cold():
    projector = LimitProjector()
    problem = build_projection_problem(cosine_reference(), DT, **LEG)
    projector.solve(problem)
    again = projector.solve(problem, warm_start=False)
    assert not again.warm_started
    projector.reset()
    assert not projector.solve(problem).warm_started


def test_problem_layout_and_matrices():
    reference = cosine_reference(t0=0.0, t1=0.2)  # 11 knots, ends mid-lift
    limits: dict[str, Any] = {
        **LEG,
        "velocity_limit": [15.0, 20.0],
        "acceleration_limit": [200.0, 300.0],
    }
    problem = build_projection_problem(reference, DT, **limits)
    assert isinstance(problem, ProjectionProblem)
    n_knots, n_joints = reference.shape
    layout = problem.layout
    assert (layout.num_knots, layout.num_joints) == (n_knots, n_joints)
    assert problem.P.shape == (n_knots * n_joints,) * 2
    assert problem.A.shape == (layout.num_constraints, layout.num_variables)
    assert problem.A.shape[0] == (3 * n_knots - 3) * n_joints
    rng = np.random.default_rng(0)
    q = rng.normal(size=(n_knots, n_joints))
    x = q.reshape(-1)
    assert x[layout.variable_index(4, 1)] == q[4, 1]
    ax = problem.A @ x
    np.testing.assert_allclose(ax[layout.position_rows], q.reshape(-1))
    np.testing.assert_allclose(ax[layout.velocity_rows], (np.diff(q, axis=0) / DT).reshape(-1))
    np.testing.assert_allclose(
        ax[layout.acceleration_rows], (np.diff(q, n=2, axis=0) / DT**2).reshape(-1)
    )
    np.testing.assert_allclose(problem.unpack(x), q)
    np.testing.assert_allclose(problem.q, -reference.reshape(-1))
    # Boundary conditions live in l = u rows.
    pos_l = problem.l[layout.position_rows].reshape(n_knots, n_joints)
    pos_u = problem.u[layout.position_rows].reshape(n_knots, n_joints)
    np.testing.assert_array_equal(pos_l[[0, -1]], pos_u[[0, -1]])
    vel_u = problem.u[layout.velocity_rows].reshape(n_knots - 1, n_joints)
    np.testing.assert_array_equal(vel_u[[0, -1]], 0.0)


def test_reachability_check_is_exact():
    v, a, n_knots, dt = 1.0, 10.0, 20, 0.05
    reach = max_reachable_displacement(v, a, n_knots, dt, rest_at_ends=True)
    # Speed envelope min(1, 0.5 c_k), c = 0, 1, ..., 8, 9, 8, ..., 0 over 19 intervals.
    c = np.minimum(np.arange(19), 18 - np.arange(19))
    assert reach == pytest.approx(dt * np.minimum(v, a * dt * c).sum())
    reference = np.zeros((n_knots, 1))
    limits: dict[str, Any] = {"velocity_limit": v, "acceleration_limit": a}
    inside = project_onto_limits(reference, dt, end=[0.999 * reach], **limits)
    assert_feasible(inside, end=[0.999 * reach])
    with pytest.raises(InvalidValueError):
        build_projection_problem(reference, dt, end=[1.001 * reach], **limits)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"position_lower": 0.5}, "start"),  # start (0) below the lower limit
        ({"position_lower": -1.0, "position_upper": -0.1}, "start"),
        ({"end": [2.0, 0.0], "position_upper": 1.0}, "end"),
        ({"end": [1.0, 0.0], "velocity_limit": 0.5}, "velocity_limit"),  # needs >= 1/1.9 rad/s
        ({"end": [1.0, 0.0], "acceleration_limit": 1.0}, "acceleration_limit"),
        ({"position_lower": 1.0, "position_upper": -1.0}, "position_lower"),
        ({"velocity_limit": 0.0}, "velocity_limit"),
        ({"velocity_limit": [1.0, -1.0]}, "velocity_limit"),
        ({"acceleration_limit": float("nan")}, "acceleration_limit"),
        ({"position_lower": [-1.0, -1.0, -1.0]}, "position_lower"),
        ({"velocity_limit": [1.0, 1.0, 1.0]}, "velocity_limit"),
        ({"weights": 0.0}, "weights"),
        ({"start": [0.0]}, "start"),
        ({"end": [float("inf"), 0.0]}, "end"),
    ],
)
def test_invalid_or_infeasible_inputs_raise(kwargs, field):
    reference = np.zeros((21, 2))  # 21 knots x 0.1 s
    with pytest.raises(InvalidValueError) as info:
        build_projection_problem(reference, 0.1, **kwargs)
    assert info.value.field == field
    assert info.value.valid


@pytest.mark.parametrize(
    ("reference", "dt", "field"),
    [
        (np.zeros(10), 0.1, "reference"),
        (np.zeros((2, 2)), 0.1, "reference"),
        (np.full((10, 2), np.nan), 0.1, "reference"),
        (np.zeros((10, 2)), 0.0, "dt"),
        (np.zeros((10, 2)), float("inf"), "dt"),
    ],
)
def test_bad_reference_or_dt_raise(reference, dt, field):
    with pytest.raises(InvalidValueError) as info:
        build_projection_problem(reference, dt)
    assert info.value.field == field


def test_too_few_knots_to_move_at_rest():
    with pytest.raises(InvalidValueError) as info:
        build_projection_problem(np.zeros((3, 1)), 0.1, end=[0.1])
    assert info.value.field == "reference"


def test_osqp_failures_raise_solver_error_and_drop_the_instance():
    # Time-varying bounds that pass the (constant-bound) reachability check but are infeasible:
    # knot 5 must be >= 1 rad, yet 0.1 rad/s over 5 intervals of 0.1 s reaches only 0.05 rad.
    n_knots = 11
    reference = np.zeros((n_knots, 1))
    lower = np.full((n_knots, 1), -1.0)
    lower[5] = 1.0
    projector = LimitProjector()
    with pytest.raises(SolverError) as info:
        projector.project(
            reference, 0.1, position_lower=lower, position_upper=2.0, velocity_limit=0.1
        )
    assert info.value.solver == "osqp"
    assert "infeasible" in info.value.status
    # The failed instance is not reused: the next solve of the same structure is cold.
    ok = projector.project(reference, 0.1, velocity_limit=0.1)
    assert not ok.warm_started


def test_iteration_limit_raises_solver_error():
    projector = LimitProjector(osqp_settings={"max_iter": 5})
    with pytest.raises(SolverError) as info:
        projector.project(cosine_reference(), DT, **LEG)
    assert "maximum iterations" in info.value.status


def test_solution_violating_the_tolerance_raises():
    # A loose OSQP tolerance without polishing returns a slightly infeasible point as "solved";
    # the projector's own check must refuse it.
    projector = LimitProjector(
        feasibility_tolerance=1e-9,
        osqp_settings={"eps_abs": 1e-2, "eps_rel": 1e-2, "polishing": False},
    )
    with pytest.raises(SolverError) as info:
        projector.project(cosine_reference(), DT, **LEG)
    assert "violates" in str(info.value)


def test_invalid_projector_settings():
    with pytest.raises(InvalidValueError):
        LimitProjector(feasibility_tolerance=0.0)
