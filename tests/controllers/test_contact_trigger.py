import numpy as np
import pytest

from controllers.contact_trigger import (
    NOT_LIFTING,
    ContactTrigger,
    PeriodicConfig,
    PeriodicSchedule,
    TriggerConfig,
)
from models.errors import InvalidValueError

ON, OFF = 50.0, 0.0
# 50 Hz, window 3, no arming, lift 30 steps, refractory 10 steps, follow 15 steps.
NO_ARM = TriggerConfig(arm_delay=0.0)


def run(trigger, forces):
    """Feed a 1-env trigger frames of (left, right) forces; return per-step started, lift_time."""
    started, lift_time, lifting = [], [], []
    for frame in forces:
        trigger.step(np.array([frame], dtype=float))
        started.append(trigger.started[0].copy())
        lift_time.append(trigger.lift_time[0].copy())
        lifting.append(trigger.lifting[0].copy())
    return np.array(started), np.array(lift_time), np.array(lifting)


def start_steps(started, leg):
    """1-based step numbers at which ``leg`` started a lift."""
    return list(np.flatnonzero(started[:, leg]) + 1)


def test_single_stable_contact_lifts_that_leg_then_the_other_follows():
    started, lift_time, _ = run(ContactTrigger(1, NO_ARM), [(ON, OFF)] * 20)
    assert start_steps(started, 0) == [3]  # stable on frame 3 (window 3), not before
    assert start_steps(started, 1) == [18]  # 3 + 0.3 s / 0.02 s
    assert lift_time[2, 0] == 0.0 and lift_time[2, 1] == NOT_LIFTING
    assert lift_time[17] == pytest.approx([0.3, 0.0])


def test_single_contact_without_follow_lifts_one_leg_only():
    trig = ContactTrigger(1, TriggerConfig(arm_delay=0.0, follow_delay=None))
    started, _, lifting = run(trig, [(OFF, ON)] * 40)
    assert start_steps(started, 1) == [3] and start_steps(started, 0) == []
    assert not lifting[:, 0].any()


def test_both_stable_larger_current_force_lifts_first():
    started, _, _ = run(ContactTrigger(1, NO_ARM), [(40.0, 60.0)] * 20)
    assert start_steps(started, 1) == [3] and start_steps(started, 0) == [18]
    # Only the force of the deciding frame counts.
    started, _, _ = run(ContactTrigger(1, NO_ARM), [(40.0, 90.0), (40.0, 90.0), (70.0, 60.0)])
    assert start_steps(started, 0) == [3] and start_steps(started, 1) == []


def test_tie_lifts_left():
    started, _, _ = run(ContactTrigger(1, NO_ARM), [(55.0, 55.0)] * 3)
    assert start_steps(started, 0) == [3] and start_steps(started, 1) == []


def test_stability_first_beats_a_larger_unstable_force():
    frames = [(ON, OFF), (ON, 200.0), (ON, 200.0)]  # right over threshold, not yet stable
    trig = ContactTrigger(1, NO_ARM)
    started, _, _ = run(trig, frames)
    assert trig.stable[0].tolist() == [True, False]
    assert start_steps(started, 0) == [3] and start_steps(started, 1) == []


def test_flicker_never_triggers_with_window_3():
    flicker = [(ON, ON), (ON, ON), (OFF, OFF)] * 20  # 2 on, 1 off, 2 on, ...
    trig = ContactTrigger(1, NO_ARM)
    started, _, lifting = run(trig, flicker)
    assert not started.any() and not lifting.any() and trig.trigger_count[0] == 0
    frames = [(ON, OFF), (ON, OFF), (OFF, OFF), (ON, OFF), (ON, OFF), (ON, OFF)]
    started, _, _ = run(ContactTrigger(1, NO_ARM), frames)
    assert start_steps(started, 0) == [6]  # the third consecutive frame


def test_at_threshold_is_not_over():
    started, _, _ = run(ContactTrigger(1, NO_ARM), [(30.0, 30.0)] * 10)
    assert not started.any()


def test_no_trigger_during_arm_delay_and_window_fills_meanwhile():
    started, _, _ = run(ContactTrigger(1), [(ON, OFF)] * 60)
    assert start_steps(started, 0) == [50]  # 1.0 s / 0.02 s after the reset


def test_reset_of_one_env_leaves_the_others_alone():
    trig = ContactTrigger(3)
    push = np.tile([ON, OFF], (3, 1))
    for _ in range(55):
        trig.step(push)
    before = (trig.lifting.copy(), trig.lift_time.copy(), trig.lift_count.copy())
    trig.reset([1])
    assert not trig.lifting[1].any() and trig.lift_count[1] == 0
    assert (trig.lift_time[1] == NOT_LIFTING).all()
    for i in (0, 2):
        assert (trig.lifting[i] == before[0][i]).all()
        assert (trig.lift_time[i] == before[1][i]).all() and trig.lift_count[i] == before[2][i]
    starts = []
    for _ in range(60):
        trig.step(push)
        starts.append(trig.started[1, 0])
    assert start_steps(np.array(starts)[:, None], 0) == [50]  # env 1 re-armed from its reset
    trig.reset(np.array([True, False, False]))
    # Env 2 after 115 steps: left 50, right follows 65, left again 95 (when the right lift ends),
    # right follows 110. Env 1 after 60 steps: left 50 only.
    assert trig.lift_count.tolist() == [0, 1, 4]


def test_no_retrigger_while_lifting_or_refractory():
    trig = ContactTrigger(1, TriggerConfig(arm_delay=0.0, follow_delay=None))
    started, _, lifting = run(trig, [(ON, OFF)] * 100)
    # Lift 3..32 (30 steps), refractory 33..42, next lift 43, then 83.
    assert start_steps(started, 0) == [3, 43, 83]
    assert lifting[2:32, 0].all() and not lifting[32:42, 0].any()
    assert trig.trigger_count[0] == 3


def test_lift_time_advances_by_dt_and_lift_ends_after_lift_duration():
    trig = ContactTrigger(1, TriggerConfig(arm_delay=0.0, follow_delay=None))
    _, lift_time, lifting = run(trig, [(ON, OFF)] * 3 + [(OFF, OFF)] * 40)
    np.testing.assert_allclose(lift_time[2:32, 0], 0.02 * np.arange(30))
    assert (lift_time[32:, 0] == NOT_LIFTING).all() and not lifting[32:].any()
    assert lifting[2:32, 0].all() and not lifting[:2].any()


def test_other_leg_waits_while_a_leg_lifts_without_follow():
    trig = ContactTrigger(1, TriggerConfig(arm_delay=0.0, follow_delay=None))
    started, _, _ = run(trig, [(ON, OFF)] * 4 + [(ON, ON)] * 40)
    assert start_steps(started, 0) == [3]
    assert start_steps(started, 1) == [33]  # when the left lift ends ("the other supports")


def test_follow_waits_for_a_busy_leg_and_own_trigger_cancels_pending_follow():
    # window 1, lift 5 steps, refractory 10, follow 6 steps.
    cfg = TriggerConfig(window=1, arm_delay=0.0, follow_delay=0.12, lift_duration=0.1)
    frames = [(OFF, ON)] + [(OFF, OFF)] * 4 + [(ON, OFF)] + [(OFF, OFF)] * 30
    started, _, _ = run(ContactTrigger(1, cfg), frames)
    assert start_steps(started, 1) == [1, 16]  # follow due at 12, right busy until 15
    assert start_steps(started, 0) == [6]  # its own trigger at 6 cancelled the follow due at 7


def test_any_contact_triggered_and_counts():
    trig = ContactTrigger(1, NO_ARM)
    for _ in range(20):
        trig.step([[ON, OFF]])
        assert trig.any_contact_triggered[0] == trig.lifting[0].any()
    assert trig.lift_count[0] == 2 and trig.trigger_count[0] == 1


def test_outputs_are_read_only_views():
    trig = ContactTrigger(2)
    view = trig.lifting
    with pytest.raises(ValueError):
        view[0, 0] = True
    trig.reset()
    for _ in range(53):
        trig.step([[ON, OFF], [OFF, OFF]])
    assert view[0, 0] and not view[1].any()  # the view follows the state


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"threshold": 0.0}, "threshold"),
        ({"window": 0}, "window"),
        ({"window": 2.5}, "window"),
        ({"arm_delay": -0.1}, "arm_delay"),
        ({"follow_delay": -0.02}, "follow_delay"),
        ({"lift_duration": 0.005}, "lift_duration"),
        ({"refractory": float("nan")}, "refractory"),
        ({"dt": 0.0}, "dt"),
    ],
)
def test_bad_config_raises_typed_error(kwargs, field):
    with pytest.raises(InvalidValueError) as info:
        TriggerConfig(**kwargs)
    assert info.value.field == field


def test_bad_inputs_raise():
    with pytest.raises(InvalidValueError):
        ContactTrigger(0)
    with pytest.raises(InvalidValueError) as info:
        ContactTrigger(3).step(np.zeros((3, 4)))
    assert info.value.field == "force_xy"
    with pytest.raises(InvalidValueError):
        PeriodicConfig(period=0.2, lift_duration=0.6)  # a leg would restart while lifting
    with pytest.raises(InvalidValueError):
        PeriodicConfig(first_leg=2)


def test_periodic_schedule_timing():
    sched = PeriodicSchedule(2, PeriodicConfig(period=0.6, lift_duration=0.4, arm_delay=1.0))
    started, lifting = [], []
    for _ in range(200):
        sched.step(np.full((2, 2), 500.0))  # forces are ignored
        started.append(sched.started[0].copy())
        lifting.append(sched.lifting[0].copy())
    started, lifting = np.array(started), np.array(lifting)
    assert start_steps(started, 0) == [50, 110, 170]
    assert start_steps(started, 1) == [80, 140, 200]
    assert lifting[49:69, 0].all() and not lifting[69:109, 0].any()
    assert sched.lift_count.tolist() == [6, 6] and sched.trigger_count.tolist() == [0, 0]
    assert not sched.stable.any()
    np.testing.assert_allclose(sched.lift_time[:, 1], 0.0)
    sched.reset([0])
    sched.step()
    assert not sched.lifting[0].any() and sched.lifting[1, 1]


class ReferenceTrigger:
    """One env, plain Python, written from the module docstring's rules."""

    def __init__(self, cfg):
        self.window, self.threshold = cfg.window, cfg.threshold
        self.arm = round(cfg.arm_delay / cfg.dt)
        self.lift = round(cfg.lift_duration / cfg.dt)
        self.busy = self.lift + round(cfg.refractory / cfg.dt)
        self.follow = None if cfg.follow_delay is None else round(cfg.follow_delay / cfg.dt)
        self.dt = cfg.dt
        self.reset()

    def reset(self):
        self.k, self.count = 0, 0
        self.run, self.phase, self.due = [0, 0], [-1, -1], [-1, -1]
        self.started = [False, False]

    def lifting(self, j):
        return 0 <= self.phase[j] < self.lift

    def step(self, f):
        self.k += 1
        for j in (0, 1):
            if self.phase[j] >= 0:
                self.phase[j] += 1
                if self.phase[j] >= self.busy:
                    self.phase[j] = -1
            if self.due[j] > 0:
                self.due[j] -= 1
            self.run[j] = min(self.run[j] + 1, self.window) if f[j] > self.threshold else 0
        stable = [r >= self.window for r in self.run]
        idle = [p < 0 for p in self.phase]
        cands = [
            j
            for j in (0, 1)
            if stable[j] and idle[j] and self.k >= self.arm and not self.lifting(1 - j)
        ]
        trig = None
        if len(cands) == 2:
            trig = 1 if f[1] > f[0] else 0
        elif cands:
            trig = cands[0]
        start = [j == trig for j in (0, 1)]
        if trig is not None:
            self.count += 1
            if self.follow is not None:
                self.due[trig], self.due[1 - trig] = -1, self.follow
        for j in (0, 1):
            if self.due[j] == 0 and idle[j] and not start[j]:
                self.due[j], start[j] = -1, True
        for j in (0, 1):
            if start[j]:
                self.phase[j] = 0
        self.started = start
        self.stable = stable

    def lift_time(self, j):
        return self.phase[j] * self.dt if self.lifting(j) else NOT_LIFTING


@pytest.mark.parametrize(
    "cfg",
    [
        TriggerConfig(arm_delay=0.1, lift_duration=0.1, follow_delay=0.06, refractory=0.04),
        TriggerConfig(window=2, arm_delay=0.0, lift_duration=0.1, follow_delay=None),
        TriggerConfig(window=1, arm_delay=0.0, lift_duration=0.1, follow_delay=0.12),
    ],
)
def test_vectorised_equals_one_env_at_a_time(cfg):
    rng = np.random.default_rng(0)
    num_envs, num_steps = 1000, 80
    # Runs of contact: each wheel switches on/off with probability 0.3 per frame; integer-valued
    # forces so that ties happen.
    on = np.cumsum(rng.random((num_steps, num_envs, 2)) < 0.3, axis=0) % 2 == 1
    forces = np.where(on, rng.integers(31, 34, on.shape), rng.integers(0, 31, on.shape))
    resets = rng.random((num_steps, num_envs)) < 0.02
    trig = ContactTrigger(num_envs, cfg)
    refs = [ReferenceTrigger(cfg) for _ in range(num_envs)]
    for t in range(num_steps):
        trig.reset(np.flatnonzero(resets[t]))
        trig.step(forces[t])
        for i, ref in enumerate(refs):
            if resets[t, i]:
                ref.reset()
            ref.step(forces[t, i])
        assert trig.started.tolist() == [r.started for r in refs]
        assert trig.stable.tolist() == [r.stable for r in refs]
        assert trig.lifting.tolist() == [[r.lifting(0), r.lifting(1)] for r in refs]
        expected = [[r.lift_time(0), r.lift_time(1)] for r in refs]
        np.testing.assert_allclose(trig.lift_time, expected)
        assert trig.trigger_count.tolist() == [r.count for r in refs]
        np.testing.assert_array_equal(trig.any_contact_triggered, trig.lifting.any(axis=1))
    assert trig.trigger_count.sum() > 100  # the sequences exercised the rules


def test_forced_leg_lifts_without_force_and_obeys_support_and_arming():
    trig = ContactTrigger(2, TriggerConfig(arm_delay=0.04, follow_delay=None))
    none = np.zeros((2, 2), bool)
    left = np.array([[True, False], [False, False]])
    trig.step(np.zeros((2, 2)), left)  # step 1: not armed yet (arms at step 2)
    assert not trig.started.any()
    trig.step(np.zeros((2, 2)), left)
    assert trig.started[0].tolist() == [True, False] and not trig.started[1].any()
    # While the left leg lifts, a forced right leg waits: the other leg keeps support.
    trig.step(np.zeros((2, 2)), np.array([[False, True], [False, False]]))
    assert not trig.started.any() and trig.lifting[0, 0]
    trig.step(np.zeros((2, 2)), none)
    assert trig.trigger_count.tolist() == [1, 0]


def test_forced_and_real_contact_pick_one_leg_by_force():
    trig = ContactTrigger(1, NO_ARM)
    for _ in range(2):
        trig.step(np.array([[OFF, ON]]))
    trig.step(np.array([[OFF, ON]]), np.array([[True, False]]))
    # Both candidates: the stable right wheel pushes harder than the forced left (force 0).
    assert trig.started[0].tolist() == [False, True]


def test_forced_of_wrong_shape_raises():
    with pytest.raises(InvalidValueError, match="forced"):
        ContactTrigger(2, NO_ARM).step(np.zeros((2, 2)), np.zeros((1, 2), bool))


def test_every_lift_lasts_the_papers_T_by_default() -> None:
    """One declaration of the 0.6 s lift: the trigger, the ablation's schedule, the optimizer."""
    import ast
    import inspect

    import controllers.contact_trigger as trigger_module
    import controllers.lift_optimizer as optimizer_module
    from controllers.cosine import PAPER_PERIOD
    from controllers.lift_optimizer import LiftProblem

    assert TriggerConfig().lift_duration == PAPER_PERIOD
    assert PeriodicConfig().lift_duration == PeriodicConfig().period == PAPER_PERIOD
    assert LiftProblem(step_height=0.1).duration == PAPER_PERIOD
    # No module that plays or plans the lift writes the number itself.
    for module in (trigger_module, optimizer_module):
        numbers = {
            node.value
            for node in ast.walk(ast.parse(inspect.getsource(module)))
            if isinstance(node, ast.Constant) and isinstance(node.value, float)
        }
        assert PAPER_PERIOD not in numbers, module.__name__
