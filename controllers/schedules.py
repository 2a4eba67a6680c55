"""Feedforward-gain schedules ``k_ff(n)`` over the training iteration ``n``.

The fused leg action is ``a = k_fb a_pi + k_ff(n) a_ff`` (CTBC, section "Feedforward Instruction
Learning"). The paper anneals the feedforward gain linearly to zero,

    k_ff(n) = max(0, k0 - n k0 / N_ann),

so the deployed policy climbs on its own (:class:`LinearAnnealing`). The residual deployment mode of
the design keeps the instruction in the deployed controller with a fixed gain
(:class:`ConstantGain`). :class:`CosineAnnealing` (keeps the guide longer at the start, lands
softly at the end) and :class:`ExponentialDecay` (drops it fast, long tail) are alternatives to
compare against the paper's uniform rate.

The policy gain ``k_fb`` is not scheduled: it stays :data:`DEFAULT_K_FB` = 1. The paper writes
it as a constant, and annealing it would change the policy's action scale while PPO learns (its
Gaussian's standard deviation and the last-action observation would no longer mean the same thing
over training). Scheduling only ``k_ff`` keeps the policy's output a plain joint-offset command.

Every schedule is a frozen dataclass with ``__call__(n) -> float`` and a ``name`` class attribute,
so ``schedule_from_name(s.name, **dataclasses.asdict(s))`` rebuilds ``s`` from a saved config.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from models.errors import InvalidValueError, UnknownNameError

DEFAULT_K_FB = 1.0
"""Policy gain ``k_fb`` [-]: constant, as in the paper (see the module docstring)."""


class KffSchedule(Protocol):
    """Anything that maps a training iteration to a feedforward gain."""

    name: ClassVar[str]

    def __call__(self, n: float) -> float:
        """Gain ``k_ff`` [-] at training iteration ``n`` (>= 0)."""
        ...

    @property
    def final_gain(self) -> float:
        """Gain as ``n`` grows without bound: 0 means the deployed policy runs without ``a_ff``."""
        ...


@dataclass(frozen=True)
class LinearAnnealing:
    """The paper's schedule ``k_ff(n) = max(0, k0 - n k0 / N_ann)``: zero from ``N_ann`` on."""

    name: ClassVar[str] = "linear"

    annealing_iterations: int
    """``N_ann``: the iteration at which ``k_ff`` reaches zero [iterations], > 0."""
    k0: float = 1.0
    """Initial gain ``k0`` [-], >= 0."""

    def __post_init__(self) -> None:
        _check_gain("k0", self.k0)
        _check_iterations("annealing_iterations", self.annealing_iterations)

    def __call__(self, n: float) -> float:
        """Gain at iteration ``n`` (>= 0)."""
        _check_n(n)
        return max(0.0, self.k0 - n * self.k0 / self.annealing_iterations)

    @property
    def final_gain(self) -> float:
        """Always 0: the paper's deployment runs the network alone."""
        return 0.0


@dataclass(frozen=True)
class ConstantGain:
    """Residual mode: ``k_ff(n) = k`` for every ``n`` (the instruction stays when deployed)."""

    name: ClassVar[str] = "constant"

    k: float = 1.0
    """The fixed gain [-], >= 0."""

    def __post_init__(self) -> None:
        _check_gain("k", self.k)

    def __call__(self, n: float) -> float:
        """Gain at iteration ``n`` (>= 0): always ``k``."""
        _check_n(n)
        return float(self.k)

    @property
    def final_gain(self) -> float:
        """``k``: the deployed controller must carry the instruction and the trigger if > 0."""
        return float(self.k)


@dataclass(frozen=True)
class CosineAnnealing:
    """Half-cosine from ``k0`` to ``k_final`` over ``N_ann`` iterations, then ``k_final``.

    ``k_ff(n) = k_final + (k0 - k_final) (1 + cos(pi min(n, N_ann) / N_ann)) / 2``: flat at the
    start (the policy keeps the full guide while it first learns to lift) and flat at the end.
    """

    name: ClassVar[str] = "cosine"

    annealing_iterations: int
    """``N_ann``: the iteration at which ``k_final`` is reached [iterations], > 0."""
    k0: float = 1.0
    """Initial gain [-], >= 0."""
    k_final: float = 0.0
    """Gain from ``N_ann`` on [-], 0 <= ``k_final`` <= ``k0``; > 0 gives a residual mode."""

    def __post_init__(self) -> None:
        _check_gain("k0", self.k0)
        _check_gain("k_final", self.k_final)
        if self.k_final > self.k0:
            raise InvalidValueError(
                "k_final", self.k_final, f"<= k0 = {self.k0}", "use ConstantGain to keep a gain"
            )
        _check_iterations("annealing_iterations", self.annealing_iterations)

    def __call__(self, n: float) -> float:
        """Gain at iteration ``n`` (>= 0)."""
        _check_n(n)
        phase = min(n, self.annealing_iterations) / self.annealing_iterations
        return self.k_final + (self.k0 - self.k_final) * 0.5 * (1.0 + math.cos(math.pi * phase))

    @property
    def final_gain(self) -> float:
        """``k_final``."""
        return float(self.k_final)


@dataclass(frozen=True)
class ExponentialDecay:
    """``k_ff(n) = k0 2^(-n / half_life)``, optionally cut to exactly 0 from ``zero_after`` on.

    Fast early decay with a long tail; without ``zero_after`` the gain never reaches zero, so a
    paper-style deployment (network alone) needs the cut.
    """

    name: ClassVar[str] = "exponential"

    half_life_iterations: float
    """Iterations over which the gain halves [iterations], > 0."""
    k0: float = 1.0
    """Initial gain [-], >= 0."""
    zero_after: int | None = None
    """Iteration from which the gain is exactly 0 [iterations], > 0; None: never."""

    def __post_init__(self) -> None:
        _check_gain("k0", self.k0)
        h = self.half_life_iterations
        if not (math.isfinite(h) and h > 0):
            raise InvalidValueError("half_life_iterations", h, "> 0 iterations (finite)")
        if self.zero_after is not None:
            _check_iterations("zero_after", self.zero_after)

    def __call__(self, n: float) -> float:
        """Gain at iteration ``n`` (>= 0)."""
        _check_n(n)
        if self.zero_after is not None and n >= self.zero_after:
            return 0.0
        return self.k0 * 2.0 ** (-n / self.half_life_iterations)

    @property
    def final_gain(self) -> float:
        """0 (reached at ``zero_after``, or only in the limit without it)."""
        return 0.0


SCHEDULES: dict[str, type[LinearAnnealing | ConstantGain | CosineAnnealing | ExponentialDecay]] = {
    cls.name: cls for cls in (LinearAnnealing, ConstantGain, CosineAnnealing, ExponentialDecay)
}
"""Schedule classes by name: ``linear`` (the paper's), ``constant``, ``cosine``, ``exponential``."""


def schedule_from_name(name: str, **params: Any) -> KffSchedule:
    """Build a schedule from its name and parameters (as saved in a config).

    Args:
        name: One of :data:`SCHEDULES` (``linear``, ``constant``, ``cosine``, ``exponential``).
        **params: The schedule's fields, e.g. ``annealing_iterations=2000, k0=1.0``.

    Returns:
        The schedule.

    Raises:
        UnknownNameError: An unknown schedule name or parameter name.
        InvalidValueError: A missing required parameter or a value out of range.
    """
    if name not in SCHEDULES:
        raise UnknownNameError("k_ff schedule", name, SCHEDULES)
    cls = SCHEDULES[name]
    fields = dataclasses.fields(cls)
    valid = [f.name for f in fields]
    for key in params:
        if key not in valid:
            raise UnknownNameError(f"{name!r} schedule parameter", key, valid)
    for f in fields:
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.name not in params:
            raise InvalidValueError(
                f.name, None, f"required by the {name!r} schedule", f"pass {f.name}=..."
            )
    return cls(**params)


def _check_gain(field: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise InvalidValueError(field, value, ">= 0 (finite)", "a negative gain inverts the lift")


def _check_iterations(field: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
        raise InvalidValueError(field, value, "an integer > 0 [iterations]")


def _check_n(n: float) -> None:
    if not (math.isfinite(n) and n >= 0):
        raise InvalidValueError("n", n, "a training iteration >= 0")
