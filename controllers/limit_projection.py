r"""Project a joint profile onto position, velocity and acceleration limits with OSQP.

A reference profile ``R`` of ``J`` joints on a uniform grid of ``N`` knots (step ``dt``) is
replaced by the closest profile ``Q`` (weighted least squares) that a robot can follow. The
decision variable is ``x = Q.reshape(-1)``, i.e. ``x[k J + j] = Q[k, j]``, and the QP is::

    minimize    1/2 sum_{k,j} w_kj (Q_kj - R_kj)^2   =  1/2 x' P x + q' x + const,
                                                          P = diag(w),  q = -w * r
    subject to  lo_kj <= Q_kj <= hi_kj                               k = 0 .. N-1   (position)
                Q_0 = s,  Q_{N-1} = e                                                (boundary)
                -v_j <= (Q_{k+1,j} - Q_kj) / dt <= v_j               k = 0 .. N-2   (velocity)
                (Q_1 - Q_0) / dt = 0,  (Q_{N-1} - Q_{N-2}) / dt = 0                  (rest at ends)
                -a_j <= (Q_{k+2,j} - 2 Q_{k+1,j} + Q_kj) / dt^2 <= a_j   k = 0 .. N-3   (accel.)

written for OSQP as ``l <= A x <= u`` with, for ``D1`` the ``(N-1, N)`` forward-difference and
``D2`` the ``(N-2, N)`` second-difference matrix,

    A = [ I_N (x) I_J ;  (D1 (x) I_J) / dt ;  (D2 (x) I_J) / dt^2 ],

rows in that order (see :class:`ProjectionLayout`), in physical units (rad, rad/s, rad/s^2). The
boundary conditions are the first and last rows of the position and velocity blocks with
``l = u``, so the sparsity of ``P`` and ``A`` depends on ``(N, J)`` only and one OSQP instance can
be warm-started across references, limits and ``dt``.

Velocity is the forward difference (one value per interval, ``(N-1, J)``) and acceleration the
second difference (one per interior knot, ``(N-2, J)``); "rest at the ends" therefore means
``Q_1 = Q_0`` and ``Q_{N-1} = Q_{N-2}``. A sampled cosine starts moving at its first interval, so
pad it with a knot of rest before and after if it should pass unchanged.

The joints are projected independently (the QP is separable per joint): a knee that gets
flattened by its speed limit no longer keeps the instruction's hip:knee = 1:2 ratio, so the wheel
path changes; check the projected instruction's clearance, or retime it, where that matters.

Feasibility is checked before solving. The constraints are separable per joint, and for bounds
constant in time a joint can move from ``s_j`` to ``e_j`` iff
``|e_j - s_j| <= dt sum_{k=0}^{N-2} min(v_j, a_j dt c_k)``, with ``c_k = min(k, N-2-k)`` when the
ends are at rest (else ``c_k = inf``): the speed envelope ``min(v_j, a_j dt c_k)`` is itself
feasible and bounds every feasible speed pointwise. Violations raise
:class:`~models.errors.InvalidValueError` naming the limit; an OSQP failure or a returned solution
that breaks a constraint raises :class:`~models.errors.SolverError`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from models.errors import InvalidValueError, SolverError

DEFAULT_OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "eps_prim_inf": 1e-9,
    "eps_dual_inf": 1e-9,
    "max_iter": 20000,
    "polishing": True,
    "polish_refine_iter": 10,
    "check_termination": 5,
    "scaling": 20,
    "adaptive_rho_interval": 50,
    "verbose": False,
}
"""OSQP settings used unless overridden: a tight tolerance and polishing (exact active set).

``adaptive_rho_interval`` is fixed because OSQP's default (0) times it by the setup time, which
makes iteration counts machine-dependent; 50 with 20 scaling passes gave the best warm starts on
perturbed cosine projections here (about 30 % fewer iterations than cold on average; a change that
moves many constraints in or out of the active set can take longer warm than cold: ADMM)."""


@dataclass(frozen=True)
class ProjectionLayout:
    """Where each knot and joint sits in ``x`` and in the rows of ``A``.

    Attributes:
        num_knots: ``N`` [-], >= 3.
        num_joints: ``J`` [-], >= 1.
    """

    num_knots: int
    num_joints: int

    @property
    def num_variables(self) -> int:
        """``n = N J``."""
        return self.num_knots * self.num_joints

    @property
    def num_constraints(self) -> int:
        """``m = (3 N - 3) J``."""
        return (3 * self.num_knots - 3) * self.num_joints

    @property
    def position_rows(self) -> slice:
        """Rows of ``A`` holding ``Q_kj`` [rad], ``N J`` of them, knot-major."""
        return slice(0, self.num_knots * self.num_joints)

    @property
    def velocity_rows(self) -> slice:
        """Rows holding ``(Q_{k+1,j} - Q_kj) / dt`` [rad/s], ``(N-1) J`` of them."""
        start = self.num_knots * self.num_joints
        return slice(start, start + (self.num_knots - 1) * self.num_joints)

    @property
    def acceleration_rows(self) -> slice:
        """Rows holding the second difference over ``dt^2`` [rad/s^2], ``(N-2) J`` of them."""
        start = (2 * self.num_knots - 1) * self.num_joints
        return slice(start, start + (self.num_knots - 2) * self.num_joints)

    def variable_index(self, knot: int, joint: int) -> int:
        """Index of ``Q[knot, joint]`` in ``x``."""
        return knot * self.num_joints + joint


@dataclass(frozen=True)
class ProjectionProblem:
    """The QP of the module docstring, built and checked, not yet solved.

    Attributes:
        P: Cost Hessian ``diag(w)``, ``(n, n)`` CSC, ``n = N J``.
        q: Cost gradient ``-w * r``, ``(n,)``.
        A: Constraint matrix, ``(m, n)`` CSC, ``m = (3N - 3) J``; rows per ``layout``.
        l: Lower bounds of ``A x``, ``(m,)``; ``-inf`` where unbounded.
        u: Upper bounds of ``A x``, ``(m,)``; ``+inf`` where unbounded.
        layout: Index layout of ``x`` and of the rows.
        reference: The reference profile ``R`` [rad], ``(N, J)``.
        weights: Cost weights ``w`` [1/rad^2], ``(N, J)``, > 0.
        dt: Knot spacing [s].
    """

    P: sp.csc_matrix
    q: NDArray[np.float64]
    A: sp.csc_matrix
    l: NDArray[np.float64]  # noqa: E741 (OSQP's name)
    u: NDArray[np.float64]
    layout: ProjectionLayout
    reference: NDArray[np.float64]
    weights: NDArray[np.float64]
    dt: float

    def unpack(self, x: ArrayLike) -> NDArray[np.float64]:
        """Reshape a solution vector ``(n,)`` to a profile ``(N, J)``."""
        return np.asarray(x, dtype=np.float64).reshape(
            self.layout.num_knots, self.layout.num_joints
        )

    def constraint_violation(self, x: ArrayLike) -> NDArray[np.float64]:
        """Per-row violation ``max(0, l - A x, A x - u)`` in physical units, ``(m,)``."""
        ax = self.A @ np.asarray(x, dtype=np.float64)
        return np.maximum(0.0, np.maximum(self.l - ax, ax - self.u))


@dataclass(frozen=True)
class ProjectionResult:
    """A solved projection; only returned when OSQP solved it and the solution is feasible.

    Attributes:
        success: True (failures raise instead); kept for the qpsolvers ``Solution`` shape.
        positions: Projected profile ``Q`` [rad], ``(N, J)``.
        velocities: ``diff(Q) / dt`` [rad/s], ``(N-1, J)``, one per interval.
        accelerations: ``diff(Q, 2) / dt^2`` [rad/s^2], ``(N-2, J)``, one per interior knot.
        status: OSQP's status string (``"solved"``).
        iterations: ADMM iterations [-].
        solve_time_s: Wall time of OSQP's solve (polishing included) [s].
        setup_time_s: Wall time of setup (cold) or of the data update (warm) [s].
        primal_residual: ``max(0, l - A x, A x - u)`` over rows [physical units].
        dual_residual: ``|P x + q + A' y|_inf`` [1/rad].
        duality_gap: ``|x' P x + q' x + sum(u y+ + l y-)|`` [-].
        cost: ``1/2 sum w (Q - R)^2`` [-].
        max_change: ``max |Q - R|`` [rad].
        warm_started: Whether the solve started from the previous solution of this structure.
        polished: Whether OSQP's polishing step succeeded.
        x: Primal solution ``(n,)``.
        y: Dual solution ``(m,)`` (``y_i > 0``: upper bound active; ``< 0``: lower).
        problem: The problem that was solved.
    """

    success: bool
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    status: str
    iterations: int
    solve_time_s: float
    setup_time_s: float
    primal_residual: float
    dual_residual: float
    duality_gap: float
    cost: float
    max_change: float
    warm_started: bool
    polished: bool
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    problem: ProjectionProblem


def _checked_reference(reference: ArrayLike, dt: float) -> np.ndarray:
    r = np.array(reference, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] < 3 or r.shape[1] < 1:
        raise InvalidValueError(
            "reference",
            f"array of shape {r.shape}",
            "shape (N, J) with N >= 3, J >= 1",
            "reshape one joint's profile to (N, 1)",
        )
    if not np.isfinite(r).all():
        raise InvalidValueError("reference", "array with NaN/inf", "finite angles [rad]")
    if not (math.isfinite(dt) and dt > 0.0):
        raise InvalidValueError("dt", dt, "> 0 s (finite)")
    return r


def _position_limits(
    position_lower: ArrayLike, position_upper: ArrayLike, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    lower = _broadcast("position_lower", position_lower, shape)
    upper = _broadcast("position_upper", position_upper, shape)
    if (lower > upper).any():
        k, j = np.argwhere(lower > upper)[0]
        raise InvalidValueError(
            "position_lower",
            float(lower[k, j]),
            f"<= position_upper = {upper[k, j]} (joint {j})",
            "swap or widen the limits",
        )
    return lower, upper


def build_projection_problem(
    reference: ArrayLike,
    dt: float,
    *,
    position_lower: ArrayLike = -np.inf,
    position_upper: ArrayLike = np.inf,
    velocity_limit: ArrayLike | None = None,
    acceleration_limit: ArrayLike | None = None,
    start: ArrayLike | None = None,
    end: ArrayLike | None = None,
    rest_at_ends: bool = True,
    weights: ArrayLike | None = None,
) -> ProjectionProblem:
    """Build and check the projection QP of the module docstring.

    Args:
        reference: Reference profile ``R`` [rad], ``(N, J)``, finite, ``N >= 3``.
        dt: Knot spacing [s], > 0.
        position_lower: ``lo`` [rad]: scalar, ``(J,)`` or ``(N, J)``; ``-inf`` for none.
        position_upper: ``hi`` [rad]: scalar, ``(J,)`` or ``(N, J)``; ``+inf`` for none.
        velocity_limit: ``v`` [rad/s], scalar or ``(J,)``, > 0 (``inf`` allowed); None: none.
        acceleration_limit: ``a`` [rad/s^2], scalar or ``(J,)``, > 0; None: none.
        start: ``s``, position of the first knot [rad], ``(J,)``; default ``R[0]``.
        end: ``e``, position of the last knot [rad], ``(J,)``; default ``R[-1]``.
        rest_at_ends: Impose zero velocity on the first and last interval.
        weights: ``w`` [1/rad^2], scalar, ``(J,)`` or ``(N, J)``, > 0; default 1.

    Returns:
        The problem, with ``l``/``u`` holding the limits and boundary conditions.

    Raises:
        InvalidValueError: Bad shapes or values (non-finite reference, ``lo > hi``, a limit
            ``<= 0``), boundary positions outside the position limits, or a move from ``s`` to
            ``e`` that the velocity/acceleration limits cannot make in ``N`` knots.
    """
    r = _checked_reference(reference, dt)
    n_knots, n_joints = r.shape
    layout = ProjectionLayout(n_knots, n_joints)

    lower, upper = _position_limits(position_lower, position_upper, (n_knots, n_joints))
    v = _limit("velocity_limit", velocity_limit, n_joints, "rad/s")
    a = _limit("acceleration_limit", acceleration_limit, n_joints, "rad/s^2")
    w = _broadcast("weights", 1.0 if weights is None else weights, (n_knots, n_joints))
    if not (np.isfinite(w).all() and (w > 0).all()):
        raise InvalidValueError("weights", "array", "finite and > 0 [1/rad^2]")

    s = _boundary("start", r[0] if start is None else start, n_joints, lower[0], upper[0])
    e = _boundary("end", r[-1] if end is None else end, n_joints, lower[-1], upper[-1])
    _check_reachable(s, e, v, a, n_knots, dt, rest_at_ends)

    pos_l, pos_u = lower.copy(), upper.copy()
    pos_l[0] = pos_u[0] = s
    pos_l[-1] = pos_u[-1] = e
    vel_l = np.tile(-v, (n_knots - 1, 1))
    vel_u = np.tile(v, (n_knots - 1, 1))
    if rest_at_ends:
        vel_l[[0, -1]] = vel_u[[0, -1]] = 0.0
    acc_l = np.tile(-a, (n_knots - 2, 1))
    acc_u = np.tile(a, (n_knots - 2, 1))

    return ProjectionProblem(
        P=sp.diags(w.reshape(-1), format="csc"),
        q=-(w * r).reshape(-1),
        A=_constraint_matrix(n_knots, n_joints, dt),
        l=np.concatenate([pos_l.reshape(-1), vel_l.reshape(-1), acc_l.reshape(-1)]),
        u=np.concatenate([pos_u.reshape(-1), vel_u.reshape(-1), acc_u.reshape(-1)]),
        layout=layout,
        reference=r,
        weights=w,
        dt=float(dt),
    )


@dataclass
class _CachedSolver:
    solver: osqp.OSQP
    p_data: NDArray[np.float64]
    a_data: NDArray[np.float64]


class LimitProjector:
    """Solves :class:`ProjectionProblem` s, one warm-started OSQP instance per ``(N, J)``.

    A repeated solve with the same ``(N, J)`` updates ``q``, ``l``, ``u`` (and the matrix values
    if ``dt`` or the weights changed) and starts from the previous primal-dual solution.

    Args:
        feasibility_tolerance: Largest constraint violation accepted in a returned solution,
            relative to ``max(1, |bound|)`` of each row [-].
        osqp_settings: Overrides of :data:`DEFAULT_OSQP_SETTINGS`.
    """

    def __init__(
        self,
        feasibility_tolerance: float = 1e-6,
        osqp_settings: Mapping[str, Any] | None = None,
    ) -> None:
        if not (math.isfinite(feasibility_tolerance) and feasibility_tolerance > 0):
            raise InvalidValueError("feasibility_tolerance", feasibility_tolerance, "> 0")
        self.feasibility_tolerance = feasibility_tolerance
        self.settings = {**DEFAULT_OSQP_SETTINGS, **(osqp_settings or {})}
        self._cache: dict[tuple[int, int], _CachedSolver] = {}

    def reset(self) -> None:
        """Forget every OSQP instance (the next solve of each structure is cold)."""
        self._cache.clear()

    def project(self, reference: ArrayLike, dt: float, **limits: Any) -> ProjectionResult:
        """Build the problem with :func:`build_projection_problem` and solve it.

        Args:
            reference: Reference profile [rad], ``(N, J)``.
            dt: Knot spacing [s].
            **limits: The keyword arguments of :func:`build_projection_problem`.

        Returns:
            The projection.

        Raises:
            InvalidValueError: See :func:`build_projection_problem`.
            SolverError: See :meth:`solve`.
        """
        return self.solve(build_projection_problem(reference, dt, **limits))

    def solve(self, problem: ProjectionProblem, warm_start: bool = True) -> ProjectionResult:
        """Solve a built problem.

        Args:
            problem: The QP.
            warm_start: Reuse this structure's OSQP instance and last solution; False sets up a
                fresh instance (which then replaces the cached one).

        Returns:
            The projection, feasible to ``feasibility_tolerance``.

        Raises:
            SolverError: OSQP did not reach status ``solved``, or its solution violates a
                constraint by more than ``feasibility_tolerance``.
        """
        key = (problem.layout.num_knots, problem.layout.num_joints)
        l_osqp, u_osqp = _clip_infinite(problem.l), _clip_infinite(problem.u)
        cached = self._cache.get(key) if warm_start else None
        tic = time.perf_counter()
        if cached is None:
            solver = osqp.OSQP()
            solver.setup(problem.P, problem.q, problem.A, l_osqp, u_osqp, **self.settings)
            self._cache[key] = _CachedSolver(solver, problem.P.data.copy(), problem.A.data.copy())
        else:
            solver = cached.solver
            matrices: dict[str, NDArray[np.float64]] = {}
            if not np.array_equal(cached.p_data, problem.P.data):
                matrices["Px"] = problem.P.data
                cached.p_data = problem.P.data.copy()
            if not np.array_equal(cached.a_data, problem.A.data):
                matrices["Ax"] = problem.A.data
                cached.a_data = problem.A.data.copy()
            solver.update(q=problem.q, l=l_osqp, u=u_osqp, **matrices)
        setup_time = time.perf_counter() - tic
        tic = time.perf_counter()
        raw = solver.solve(raise_error=False)
        solve_time = time.perf_counter() - tic

        info = raw.info
        if info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            # A failed run leaves iterates that would poison the next warm start.
            self._cache.pop(key, None)
            raise SolverError(
                "osqp",
                str(info.status),
                f"limit projection of {key[0]} knots x {key[1]} joints, {info.iter} iterations",
            )
        x = np.array(raw.x, dtype=np.float64)
        y = np.array(raw.y, dtype=np.float64)
        return self._result(problem, x, y, info, solve_time, setup_time, cached is not None)

    def _result(
        self,
        problem: ProjectionProblem,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        info: Any,
        solve_time: float,
        setup_time: float,
        warm_started: bool,
    ) -> ProjectionResult:
        violation = problem.constraint_violation(x)
        abs_l = np.where(np.isfinite(problem.l), np.abs(problem.l), 0.0)
        abs_u = np.where(np.isfinite(problem.u), np.abs(problem.u), 0.0)
        scale = np.maximum(1.0, np.maximum(abs_l, abs_u))
        worst = int(np.argmax(violation / scale))
        if violation[worst] > self.feasibility_tolerance * scale[worst]:
            raise SolverError(
                "osqp",
                str(info.status),
                f"solution violates constraint row {worst} by {violation[worst]:.3g} "
                f"(tolerance {self.feasibility_tolerance:g} x {scale[worst]:g})",
            )
        positions = problem.unpack(x)
        dt = problem.dt
        stationarity = problem.P @ x + problem.q + problem.A.T @ y
        finite_u = np.where(np.isfinite(problem.u), problem.u, 0.0)
        finite_l = np.where(np.isfinite(problem.l), problem.l, 0.0)
        support = np.maximum(y, 0.0) * finite_u + np.minimum(y, 0.0) * finite_l
        gap = float(abs(x @ (problem.P @ x) + problem.q @ x + support.sum()))
        diff = positions - problem.reference
        return ProjectionResult(
            success=True,
            positions=positions,
            velocities=np.diff(positions, axis=0) / dt,
            accelerations=np.diff(positions, n=2, axis=0) / dt**2,
            status=str(info.status),
            iterations=int(info.iter),
            solve_time_s=solve_time,
            setup_time_s=setup_time,
            primal_residual=float(violation.max()),
            dual_residual=float(np.abs(stationarity).max()),
            duality_gap=gap,
            cost=float(0.5 * np.sum(problem.weights * diff**2)),
            max_change=float(np.abs(diff).max()),
            warm_started=warm_started,
            polished=int(info.status_polish) == 1,
            x=x,
            y=y,
            problem=problem,
        )


def project_onto_limits(reference: ArrayLike, dt: float, **limits: Any) -> ProjectionResult:
    """One-shot projection with a fresh :class:`LimitProjector` (no warm start).

    Args:
        reference: Reference profile [rad], ``(N, J)``.
        dt: Knot spacing [s].
        **limits: The keyword arguments of :func:`build_projection_problem`.

    Returns:
        The projection.

    Raises:
        InvalidValueError: See :func:`build_projection_problem`.
        SolverError: See :meth:`LimitProjector.solve`.
    """
    return LimitProjector().project(reference, dt, **limits)


def max_reachable_displacement(
    velocity_limit: float, acceleration_limit: float, num_knots: int, dt: float, rest_at_ends: bool
) -> float:
    """Largest ``|e - s|`` one joint can move in ``num_knots`` knots under the given limits.

    ``dt sum_k min(v, a dt c_k)`` with ``c_k = min(k, N-2-k)`` when the ends are at rest (see
    the module docstring); exact for position bounds constant in time.

    Args:
        velocity_limit: ``v`` [rad/s], > 0, ``inf`` for none.
        acceleration_limit: ``a`` [rad/s^2], > 0, ``inf`` for none.
        num_knots: ``N`` [-], >= 2.
        dt: Knot spacing [s], > 0.
        rest_at_ends: Whether the first and last interval are at rest.

    Returns:
        The displacement [rad] (``inf`` when unbounded).
    """
    k = np.arange(num_knots - 1, dtype=np.float64)
    if not rest_at_ends:
        return float(velocity_limit * (num_knots - 1) * dt)
    c = np.minimum(k, num_knots - 2 - k)
    with np.errstate(invalid="ignore"):
        envelope = np.where(c > 0, np.minimum(velocity_limit, acceleration_limit * dt * c), 0.0)
    return float(dt * envelope.sum())


def _constraint_matrix(n_knots: int, n_joints: int, dt: float) -> sp.csc_matrix:
    """``A`` of the module docstring, assembled from triplets (``kron``/``vstack`` cost ms)."""
    n = n_knots * n_joints
    var = np.arange(n).reshape(n_knots, n_joints)
    vel_row = n + np.arange((n_knots - 1) * n_joints).reshape(n_knots - 1, n_joints)
    acc_row = (2 * n_knots - 1) * n_joints + np.arange((n_knots - 2) * n_joints).reshape(
        n_knots - 2, n_joints
    )
    rows = [var, vel_row, vel_row, acc_row, acc_row, acc_row]
    cols = [var, var[:-1], var[1:], var[:-2], var[1:-1], var[2:]]
    vals = [1.0, -1.0 / dt, 1.0 / dt, 1.0 / dt**2, -2.0 / dt**2, 1.0 / dt**2]
    data = np.concatenate([np.full(r.size, v) for r, v in zip(rows, vals, strict=True)])
    a = sp.csc_matrix(
        (
            data,
            (np.concatenate([r.ravel() for r in rows]), np.concatenate([c.ravel() for c in cols])),
        ),
        shape=((3 * n_knots - 3) * n_joints, n),
    )
    a.sort_indices()
    return a


def _broadcast(field: str, value: ArrayLike, shape: tuple[int, int]) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    try:
        out = np.broadcast_to(arr, shape).astype(np.float64)
    except ValueError:
        raise InvalidValueError(
            field, f"array of shape {arr.shape}", f"a scalar, ({shape[1]},) or {shape}"
        ) from None
    if np.isnan(out).any():
        raise InvalidValueError(field, "array with NaN", "no NaN")
    return out


def _limit(field: str, value: ArrayLike | None, n_joints: int, unit: str) -> NDArray[np.float64]:
    if value is None:
        return np.full(n_joints, np.inf)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n_joints):
        raise InvalidValueError(field, f"array of shape {arr.shape}", f"a scalar or ({n_joints},)")
    out = np.broadcast_to(arr, (n_joints,)).astype(np.float64)
    if np.isnan(out).any() or (out <= 0).any():
        raise InvalidValueError(
            field, out.tolist(), f"> 0 {unit} per joint", "pass None (or inf) for no limit"
        )
    return out


def _boundary(
    field: str,
    value: ArrayLike,
    n_joints: int,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n_joints,) or not np.isfinite(arr).all():
        raise InvalidValueError(field, arr.tolist(), f"{n_joints} finite angles [rad]")
    outside = (arr < lower) | (arr > upper)
    if outside.any():
        j = int(np.argmax(outside))
        raise InvalidValueError(
            field,
            arr.tolist(),
            f"joint {j} within [{lower[j]}, {upper[j]}] rad",
            f"move the {field} inside the position limits or widen them",
        )
    return arr


def _check_reachable(
    s: NDArray[np.float64],
    e: NDArray[np.float64],
    v: NDArray[np.float64],
    a: NDArray[np.float64],
    n_knots: int,
    dt: float,
    rest_at_ends: bool,
) -> None:
    fix = "lengthen the horizon (more knots or a larger dt), raise the limit, or move start/end"

    def reach(vj: float, aj: float) -> float:
        return max_reachable_displacement(vj, aj, n_knots, dt, rest_at_ends)

    for j, move in enumerate(np.abs(e - s)):
        if move <= reach(v[j], a[j]) * (1.0 + 1e-9) + 1e-12:
            continue
        horizon = f"a {move:.6g} rad move of joint {j} in {n_knots} knots x {dt:g} s"
        if reach(np.inf, np.inf) == 0.0:
            raise InvalidValueError(
                "reference",
                f"{n_knots} knots",
                f">= 4 knots for {horizon} at rest at both ends",
                "add knots or pass rest_at_ends=False",
            )
        if move > reach(v[j], np.inf) * (1.0 + 1e-9):
            needed = move / reach(1.0, np.inf)
            raise InvalidValueError(
                "velocity_limit", float(v[j]), f">= {needed:.6g} rad/s for {horizon}", fix
            )
        if move > reach(np.inf, a[j]) * (1.0 + 1e-9):
            needed = move / reach(np.inf, 1.0)
            raise InvalidValueError(
                "acceleration_limit", float(a[j]), f">= {needed:.6g} rad/s^2 for {horizon}", fix
            )
        raise InvalidValueError(
            "velocity_limit",
            float(v[j]),
            f"a velocity/acceleration pair that allows {horizon} (acceleration_limit={a[j]:g})",
            fix,
        )


def _clip_infinite(bounds: NDArray[np.float64]) -> NDArray[np.float64]:
    big = float(osqp.constant("OSQP_INFTY"))
    return np.clip(bounds, -big, big)
