"""``ContactTrigger``: which leg to lift when, from the wheels' horizontal contact forces.

CTBC (section "Contact-Triggered Mechanism") lifts a leg when its wheel pushes on an obstacle.
Arrays are ``(num_envs, 2)``, column 0 the left leg, 1 the right (``models.names.SIDES``); one
:meth:`ContactTrigger.step` per policy step (``dt``, 50 Hz). Durations are rounded to whole steps.
Step ``k`` is the ``k``-th call since the env's reset (its force is measured at ``k dt``). Rules:

1. Window: a wheel is over threshold in a frame when ``F > threshold``. Its contact is *stable*
   when it was over threshold in all of the last ``window`` frames (the paper's
   ``C_t = prod_i 1(F_{t-i} > tau)``); frames before a reset count as not over. The window fills
   from the first step, also while the trigger is not armed.
2. Candidates: a leg may be contact-triggered only when its contact is stable (flicker rejection:
   a single over-threshold frame never triggers, so the paper's "contact detected" means stable),
   the trigger is armed (``k dt >= arm_delay``), the leg is idle (neither lifting nor within
   ``refractory`` after its lift) and the other leg is not lifting ("the other maintains support").
3. Choice, at most one contact trigger per env and step: one candidate lifts (the paper's
   asymmetric contact and stability-first rules: a stable wheel wins over one that is merely over
   threshold, whatever its force); two candidates: the larger force of this frame lifts
   (force-dominant), a tie lifts the left leg. Lead-leg bias: a robot square to a stair meets it
   with both wheels at nearly equal forces, so the choice rests on noise and, at ties, always on
   the left; the policy may learn a habitual lead leg.
4. Follow: a contact trigger at step ``k`` makes the other leg follow at ``k + follow_delay / dt``
   ("then the other follows"); a follow waits while that leg is busy, ignores rule 2's support
   condition and schedules no follow itself; a leg's own contact trigger cancels its pending follow.
   ``follow_delay=None``: the other leg lifts only on its own contact trigger.
5. A lift lasts ``lift_duration`` (steps with ``lift_time = 0, dt, ...``): the started step has
   ``lift_time == 0``, so an instruction plays from the trigger instant. Then ``refractory``.

:class:`PeriodicSchedule` (the paper's "w/o contact-trigger" ablation) has the same interface.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.cosine import PAPER_PERIOD
from models.errors import InvalidValueError

NOT_LIFTING = -1.0
"""``lift_time`` of a leg that is not lifting [s]: the instructions give 0 offset for ``t < 0``."""

EnvIds = Sequence[int] | NDArray[np.integer] | NDArray[np.bool_] | None


def _check(field: str, value: object, ok: bool, valid: str, fix: str = "") -> None:
    if not ok:
        raise InvalidValueError(field, value, valid, fix)


def _steps(field: str, value: float, dt: float, minimum: int = 0) -> int:
    ok = isinstance(value, numbers.Real) and math.isfinite(value) and value >= 0
    _check(field, value, ok and round(value / dt) >= minimum, f">= {minimum * dt:g} s (finite)")
    return round(value / dt)


@dataclass(frozen=True)
class TriggerConfig:
    """Contact-trigger parameters (defaults: the paper's threshold and window).

    Attributes:
        threshold: xy contact force over which a frame counts as contact [N], > 0.
        window: Frames that must all be over ``threshold`` for stable contact [-], >= 1.
        arm_delay: Time after a reset before a contact may trigger [s], >= 0 (spawn drops).
        follow_delay: Delay of the other leg's lift after a contact trigger [s], >= 0, or
            ``None`` (the other leg lifts only on its own contact).
        lift_duration: Length of one lift, the instruction's duration [s], >= ``dt``; the
            paper's ``T`` (:data:`controllers.cosine.PAPER_PERIOD`).
        refractory: Time after a lift ends before that leg may lift again [s], >= 0.
        dt: Policy step [s], > 0.
    """

    threshold: float = 30.0
    window: int = 3
    arm_delay: float = 1.0
    follow_delay: float | None = 0.3
    lift_duration: float = PAPER_PERIOD
    refractory: float = 0.2
    dt: float = 0.02

    def __post_init__(self) -> None:
        _check("dt", self.dt, self.dt > 0 and math.isfinite(self.dt), "> 0 s (finite)")
        _check("threshold", self.threshold, 0 < self.threshold < math.inf, "> 0 N (finite)")
        ok = isinstance(self.window, int) and not isinstance(self.window, bool) and self.window > 0
        _check("window", self.window, ok, "an integer >= 1 [frames]", "the paper uses 3")
        for name in ("arm_delay", "refractory", "follow_delay"):
            if getattr(self, name) is not None:
                _steps(name, getattr(self, name), self.dt)
        _steps("lift_duration", self.lift_duration, self.dt, minimum=1)


@dataclass(frozen=True)
class PeriodicConfig:
    """Periodic-lift parameters: lifts alternate legs every ``period``, contact ignored.

    Attributes:
        period: Time between consecutive lift starts (alternating legs) [s], with
            ``2 period >= lift_duration`` so a leg never restarts while lifting; by default one
            lift long (each lift starts as the other leg's ends).
        lift_duration: Length of one lift [s], >= ``dt``; the paper's ``T``
            (:data:`controllers.cosine.PAPER_PERIOD`).
        arm_delay: Time after a reset of the first lift [s], >= 0.
        first_leg: Leg of the first lift after a reset: 0 left, 1 right.
        dt: Policy step [s], > 0.
    """

    period: float = PAPER_PERIOD
    lift_duration: float = PAPER_PERIOD
    arm_delay: float = 1.0
    first_leg: int = 0
    dt: float = 0.02

    def __post_init__(self) -> None:
        _check("dt", self.dt, self.dt > 0 and math.isfinite(self.dt), "> 0 s (finite)")
        lift = _steps("lift_duration", self.lift_duration, self.dt, minimum=1)
        _steps("period", self.period, self.dt, minimum=max(1, math.ceil(lift / 2)))
        _steps("arm_delay", self.arm_delay, self.dt)
        _check("first_leg", self.first_leg, self.first_leg in (0, 1), "0 (left) or 1 (right)")


def _view(a: NDArray) -> NDArray:
    v = a.view()
    v.flags.writeable = False
    return v


class LiftTimeline:
    """Per-env, per-leg lift state shared by :class:`ContactTrigger` and :class:`PeriodicSchedule`.

    The properties are read-only views of arrays updated in place by ``step`` and ``reset``.
    """

    def __init__(self, num_envs: int, dt: float, lift_s: float, refractory_s: float) -> None:
        ok = isinstance(num_envs, int | np.integer) and num_envs >= 1
        _check("num_envs", num_envs, bool(ok), "an integer >= 1")
        self.num_envs = int(num_envs)
        self.dt = dt
        self._lift_steps = _steps("lift_duration", lift_s, dt, minimum=1)
        self._busy_steps = self._lift_steps + _steps("refractory", refractory_s, dt)
        n = self.num_envs
        self._k = np.zeros(n, np.int64)  # steps since reset
        self._phase = np.full((n, 2), -1, np.int64)  # steps since the lift started; -1 idle
        self._lifting, self._started, self._stable = (np.zeros((n, 2), bool) for _ in range(3))
        self._lift_time = np.full((n, 2), NOT_LIFTING)
        self._any = np.zeros(n, bool)
        self._lift_count, self._trigger_count = np.zeros(n, np.int64), np.zeros(n, np.int64)

    def reset(self, env_ids: EnvIds = None) -> None:
        """Forget the window, lifts and counts of ``env_ids`` (indices or a mask; None: all)."""
        ids = slice(None) if env_ids is None else np.asarray(env_ids)
        self._k[ids] = 0
        self._phase[ids] = -1
        self._lift_time[ids] = NOT_LIFTING
        for a in (self._lifting, self._started, self._stable, self._any, self._lift_count):
            a[ids] = 0
        self._trigger_count[ids] = 0
        self._reset_extra(ids)

    def _reset_extra(self, ids: slice | NDArray) -> None:
        """Reset subclass state of ``ids``."""

    def _advance(self) -> None:
        self._k += 1
        self._phase[self._phase >= 0] += 1
        self._phase[self._phase >= self._busy_steps] = -1

    def _lifting_now(self) -> NDArray[np.bool_]:
        return (self._phase >= 0) & (self._phase < self._lift_steps)

    def _start(self, start: NDArray[np.bool_]) -> None:
        self._phase[start] = 0
        self._started[...] = start
        self._lift_count += start.sum(axis=1)
        self._lifting[...] = self._lifting_now()
        self._lift_time[...] = np.where(self._lifting, self._phase * self.dt, NOT_LIFTING)
        self._any[...] = self._lifting.any(axis=1)

    @property
    def lifting(self) -> NDArray[np.bool_]:
        """``(num_envs, 2)``: the leg is lifting (plays its instruction)."""
        return _view(self._lifting)

    @property
    def lift_time(self) -> NDArray[np.float64]:
        """``(num_envs, 2)``: time since the leg's lift started [s]; :data:`NOT_LIFTING` if none."""
        return _view(self._lift_time)

    @property
    def time_since_start(self) -> NDArray[np.float64]:
        """``(num_envs, 2)``: time since the leg's lift started [s], while busy.

        Busy: lifting or within the refractory time after the lift; :data:`NOT_LIFTING`
        otherwise.
        """
        return np.where(self._phase >= 0, self._phase * self.dt, NOT_LIFTING)

    @property
    def started(self) -> NDArray[np.bool_]:
        """``(num_envs, 2)``: a lift of the leg started this step."""
        return _view(self._started)

    @property
    def stable(self) -> NDArray[np.bool_]:
        """``(num_envs, 2)``: stable contact this step (always False for a periodic schedule)."""
        return _view(self._stable)

    @property
    def any_contact_triggered(self) -> NDArray[np.bool_]:
        """``(num_envs,)``: some leg is lifting (gates the paper's lifting rewards)."""
        return _view(self._any)

    @property
    def lift_count(self) -> NDArray[np.int64]:
        """``(num_envs,)``: lifts started since the env's reset (contact, follow or periodic)."""
        return _view(self._lift_count)

    @property
    def trigger_count(self) -> NDArray[np.int64]:
        """``(num_envs,)``: contact triggers since the env's reset (follows not counted)."""
        return _view(self._trigger_count)


class ContactTrigger(LiftTimeline):
    """The paper's contact trigger with the rules of the module docstring, over ``num_envs``."""

    def __init__(self, num_envs: int, config: TriggerConfig | None = None) -> None:
        self.config = c = TriggerConfig() if config is None else config
        super().__init__(num_envs, c.dt, c.lift_duration, c.refractory)
        self._arm_steps = _steps("arm_delay", c.arm_delay, c.dt)
        follow = c.follow_delay
        self._follow_steps = None if follow is None else _steps("follow_delay", follow, c.dt)
        self._frames_on = np.zeros((self.num_envs, 2), np.int64)  # capped run of frames over
        self._follow_due = np.full((self.num_envs, 2), -1, np.int64)  # steps to a follow; -1 none

    def _reset_extra(self, ids: slice | NDArray) -> None:
        self._frames_on[ids] = 0
        self._follow_due[ids] = -1

    def step(self, force_xy: ArrayLike, forced: ArrayLike | None = None) -> None:
        """Push one frame of forces and start the lifts the rules call for.

        Args:
            force_xy: ``(num_envs, 2)`` horizontal contact-force magnitude per wheel [N] (NaN
                counts as not over threshold).
            forced: Optional ``(num_envs, 2)`` bool: legs that count as stably in contact this
                step whatever their force (a training aid: the env's practice lifts on open
                ground). They still obey rule 2's idle, armed and support conditions and rule
                3's one-lift-per-step choice (a forced leg competes with force 0 when its force
                is below threshold), and they schedule a follow like any contact trigger.

        Raises:
            InvalidValueError: ``force_xy`` or ``forced`` of the wrong shape.
        """
        f = np.asarray(force_xy, dtype=float)
        n = self.num_envs
        _check("force_xy", f"shape {f.shape}", f.shape == (n, 2), f"shape ({n}, 2)")
        c = self.config
        self._advance()
        self._follow_due[self._follow_due > 0] -= 1
        over = f > c.threshold
        self._frames_on[...] = np.where(over, np.minimum(self._frames_on + 1, c.window), 0)
        self._stable[...] = self._frames_on >= c.window
        idle = self._phase < 0
        armed = (self._k >= self._arm_steps)[:, None]
        stable = self._stable
        if forced is not None:
            forced = np.asarray(forced, dtype=bool)
            _check("forced", f"shape {forced.shape}", forced.shape == (n, 2), f"shape ({n}, 2)")
            stable = stable | forced
        candidate = stable & idle & armed & ~self._lifting_now()[:, ::-1]
        right_wins = f[:, 1] > f[:, 0]
        loser = np.stack([right_wins, ~right_wins], axis=1)
        trigger = candidate & ~(candidate.all(axis=1, keepdims=True) & loser)
        self._trigger_count += trigger.sum(axis=1)
        start = trigger
        if self._follow_steps is not None:
            self._follow_due[trigger] = -1
            self._follow_due[trigger[:, ::-1]] = self._follow_steps
            follow = (self._follow_due == 0) & idle & ~trigger
            self._follow_due[follow] = -1
            start = trigger | follow
        self._start(start)


class PeriodicSchedule(LiftTimeline):
    """Lifts on a clock, contact ignored (the paper's "w/o contact-trigger" ablation).

    Lift ``n`` (``n = 0, 1, ...``) of an env starts at step ``max(1, arm_delay / dt) + n period /
    dt`` after its reset, on leg ``(first_leg + n) % 2``; no refractory.
    """

    def __init__(self, num_envs: int, config: PeriodicConfig | None = None) -> None:
        self.config = c = PeriodicConfig() if config is None else config
        super().__init__(num_envs, c.dt, c.lift_duration, 0.0)
        self._first_step = max(1, _steps("arm_delay", c.arm_delay, c.dt))
        self._period_steps = _steps("period", c.period, c.dt, minimum=1)

    def step(self, force_xy: ArrayLike | None = None, forced: ArrayLike | None = None) -> None:
        """Advance one policy step; ``force_xy`` and ``forced`` are ignored (interface parity)."""
        self._advance()
        k = self._k - self._first_step
        due = (k >= 0) & (k % self._period_steps == 0)
        leg = (self.config.first_leg + k // self._period_steps) % 2
        self._start(due[:, None] & (np.arange(2) == leg[:, None]))
