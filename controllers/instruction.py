"""``Instruction``: a feedforward leg-lift profile as a saved artefact (JSON).

An instruction is what the env plays on the hip and knee of a lifted leg from the instant the
contact trigger fires: offsets from the default pose on a time grid, with the planned base and
wheel-centre paths it was made for (world frame, base pitch zero), the obstacle, the limits it
honours and how it was solved. Every method (``cosine``, ``projected-cosine``, ``optimized``)
produces the same artefact, so the jig, the env and export treat them alike.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.errors import InvalidValueError

FORMAT = "ctbc-instruction/1"
METHODS = ("cosine", "projected-cosine", "optimized")
ARRAY_FIELDS = (
    "t",
    "hip",
    "knee",
    "q_hip",
    "q_knee",
    "base_x",
    "base_z",
    "wheel_x",
    "wheel_z",
    "hip_target",
    "knee_target",
)


@dataclass(frozen=True)
class StepGeometry:
    """The obstacle an instruction was planned for.

    Attributes:
        height: Riser height [m].
        tread: Tread depth to the next riser [m] (``inf`` for a single step).
        edge_x: World x of the riser face / tread edge [m].
    """

    height: float
    tread: float
    edge_x: float


@dataclass(frozen=True)
class SolverInfo:
    """How an instruction was computed.

    Attributes:
        name: ``"ipopt"``, ``"osqp"`` or ``"closed-form"``.
        status: The solver's own status string.
        iterations: Iterations taken (0 for closed form).
        solve_time_s: Wall-clock time of the solve [s].
    """

    name: str
    status: str
    iterations: int
    solve_time_s: float


@dataclass(frozen=True)
class Instruction:
    """A lift profile for one leg. Arrays have shape ``(N,)`` on the time grid ``t``.

    Attributes:
        robot: Robot name (preset or external URDF path).
        method: One of ``cosine``, ``projected-cosine``, ``optimized``.
        wheel_radius: Wheel radius the profile was planned with [m].
        leg: ``"L"`` or ``"R"``.
        joints: ``{"hip": name, "knee": name, "wheel": name}``.
        step: The obstacle.
        speed: Forward base speed the profile was planned for [m/s].
        t: Time since the trigger [s], starting at 0.
        hip: Hip-pitch offset from the default pose [rad].
        knee: Knee-pitch offset from the default pose [rad].
        q_hip: Absolute hip-pitch angle [rad].
        q_knee: Absolute knee-pitch angle [rad].
        base_x: Planned base x, world frame [m].
        base_z: Planned base z [m].
        wheel_x: Planned wheel-centre x [m].
        wheel_z: Planned wheel-centre z [m].
        min_clearance: How well the planned wheel path clears the step [m]: the smallest gap
            between the wheel circle and the edge corner from 0.15 s after the trigger on, or
            the (negative) depth if the circle penetrates the floor or step anywhere
            (:func:`controllers.clearance.edge_clearance`).
        limits: Joint limits honoured: ``{"hip": {...}, "knee": {...}}`` with ``position``
            [rad], ``velocity`` [rad/s], ``acceleration`` [rad/s^2], ``torque`` [N m].
        solver: How it was computed.
        params: Method parameters (amplitude, period, margin, cost, ...).
        hip_target: What the env and the jig play: the hip PD-target offset from the default
            pose [rad]. For the cosine it is the offset itself (the paper adds a_ff to the
            action); an optimized lift adds the lead a PD law needs to follow the plan,
            ``(tau + kd qd) / kp``, with tau the swing leg's inverse dynamics.
        knee_target: The same for the knee [rad].
    """

    robot: str
    method: str
    wheel_radius: float
    leg: str
    joints: dict[str, str]
    step: StepGeometry
    speed: float
    t: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    q_hip: np.ndarray
    q_knee: np.ndarray
    base_x: np.ndarray
    base_z: np.ndarray
    wheel_x: np.ndarray
    wheel_z: np.ndarray
    min_clearance: float
    limits: dict[str, dict[str, Any]]
    solver: SolverInfo
    params: dict[str, Any] = field(default_factory=dict)
    hip_target: np.ndarray | None = None
    knee_target: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, source in (("hip_target", "hip"), ("knee_target", "knee")):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.array(getattr(self, source), dtype=float))
        if self.method not in METHODS:
            raise InvalidValueError("method", self.method, f"one of {', '.join(METHODS)}")
        if self.leg not in ("L", "R"):
            raise InvalidValueError("leg", self.leg, '"L" or "R"')
        n = len(self.t)
        for name in ARRAY_FIELDS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise InvalidValueError(name, f"shape {arr.shape}", f"{n} finite numbers")
            object.__setattr__(self, name, arr)
        if n < 2 or np.any(np.diff(self.t) <= 0) or self.t[0] != 0.0:
            raise InvalidValueError("t", "grid", "an increasing time grid starting at 0 s")

    @property
    def duration(self) -> float:
        """Length of the profile [s]."""
        return float(self.t[-1])

    def offsets_at(self, time: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Hip and knee offsets [rad] at ``time`` since the trigger, linearly interpolated.

        Before 0 and after the end the offsets hold their end values (0 before the start).
        """
        tt = np.asarray(time, dtype=float)
        hip = np.interp(tt, self.t, self.hip, left=0.0, right=float(self.hip[-1]))
        knee = np.interp(tt, self.t, self.knee, left=0.0, right=float(self.knee[-1]))
        return hip, knee

    def targets_at(self, time: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Hip and knee PD-target offsets [rad] at ``time`` since the trigger (what is played).

        Linearly interpolated; 0 before the start, the end values after it.
        """
        tt = np.asarray(time, dtype=float)
        assert self.hip_target is not None and self.knee_target is not None
        hip = np.interp(tt, self.t, self.hip_target, left=0.0, right=float(self.hip_target[-1]))
        knee = np.interp(tt, self.t, self.knee_target, left=0.0, right=float(self.knee_target[-1]))
        return hip, knee

    def peak_velocity(self) -> dict[str, float]:
        """Largest |finite-difference velocity| of hip and knee [rad/s]."""
        return {
            name: float(np.max(np.abs(np.gradient(getattr(self, name), self.t))))
            for name in ("hip", "knee")
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (arrays as lists)."""
        data: dict[str, Any] = {"format": FORMAT}
        for key, value in asdict(self).items():
            data[key] = value.tolist() if isinstance(value, np.ndarray) else value
        data["step"] = _json_float(data["step"])
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Instruction:
        """Inverse of :meth:`to_dict`.

        Raises:
            InvalidValueError: Wrong format tag or missing keys.
        """
        if data.get("format") != FORMAT:
            raise InvalidValueError(
                "format", data.get("format"), FORMAT, "not an instruction file; run ctbc profile"
            )
        body = {k: v for k, v in data.items() if k != "format"}
        try:
            step = body.pop("step")
            solver = body.pop("solver")
            tread = step["tread"]
            rest: dict[str, Any] = {
                k: np.asarray(v, dtype=float) if k in ARRAY_FIELDS else v for k, v in body.items()
            }
            return cls(
                step=StepGeometry(
                    float(step["height"]),
                    math.inf if tread is None else float(tread),
                    float(step["edge_x"]),
                ),
                solver=SolverInfo(**solver),
                **rest,
            )
        except (KeyError, TypeError) as exc:
            raise InvalidValueError(
                "instruction", str(exc), "a complete instruction file", "regenerate it"
            ) from None

    def save(self, path: str | Path) -> None:
        """Write JSON atomically (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> Instruction:
        """Read a JSON instruction file.

        Raises:
            InvalidValueError: Missing file, not JSON or not an instruction.
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidValueError("instruction", str(path), "an existing JSON file")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise InvalidValueError("instruction", str(path), "valid JSON", str(exc)) from None
        return cls.from_dict(data)


def _json_float(step: dict[str, Any]) -> dict[str, Any]:
    """JSON has no infinity: an endless tread is written as null."""
    return {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in step.items()}
