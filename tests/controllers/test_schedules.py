import dataclasses

import numpy as np
import pytest

from controllers.schedules import (
    DEFAULT_K_FB,
    SCHEDULES,
    ConstantGain,
    CosineAnnealing,
    ExponentialDecay,
    LinearAnnealing,
    schedule_from_name,
)
from models.errors import InvalidValueError, UnknownNameError


def test_paper_linear_annealing_formula():
    k0, n_ann = 0.8, 1000
    s = LinearAnnealing(annealing_iterations=n_ann, k0=k0)
    for n in (0, 1, 250, 500, 999):
        assert s(n) == pytest.approx(max(0.0, k0 - n * k0 / n_ann), abs=1e-15)
    assert s(0) == k0
    assert s(500) == pytest.approx(k0 / 2)


def test_linear_annealing_hits_zero_at_n_ann_and_stays():
    s = LinearAnnealing(annealing_iterations=300, k0=1.0)
    assert s(300) == 0.0
    assert s(299) > 0.0
    assert all(s(n) == 0.0 for n in range(300, 3000, 7))
    values = [s(n) for n in range(0, 400)]
    assert np.all(np.diff(values) <= 0.0)
    assert s.final_gain == 0.0


def test_constant_gain_is_residual_mode():
    s = ConstantGain(k=0.4)
    assert all(s(n) == 0.4 for n in (0, 10, 10**6))
    assert s.final_gain == 0.4


def test_cosine_annealing():
    s = CosineAnnealing(annealing_iterations=100, k0=1.0, k_final=0.2)
    assert s(0) == pytest.approx(1.0)
    assert s(50) == pytest.approx(0.6)
    assert s(100) == pytest.approx(0.2)
    assert s(10**5) == pytest.approx(0.2)
    values = [s(n) for n in range(0, 150)]
    assert np.all(np.diff(values) <= 1e-15)
    # flat at the start: the first step loses far less than the linear schedule's k0 / N
    assert 1.0 - s(1) < 0.05 * (1.0 - 0.2) / 100
    assert CosineAnnealing(annealing_iterations=10).final_gain == 0.0


def test_exponential_decay():
    s = ExponentialDecay(half_life_iterations=50, k0=2.0)
    assert s(0) == 2.0
    assert s(50) == pytest.approx(1.0)
    assert s(100) == pytest.approx(0.5)
    assert s(10_000) > 0.0
    cut = ExponentialDecay(half_life_iterations=50, k0=2.0, zero_after=200)
    assert cut(199) > 0.0
    assert cut(200) == 0.0
    assert cut(10_000) == 0.0


def test_k_fb_stays_one():
    assert DEFAULT_K_FB == 1.0


@pytest.mark.parametrize(
    "schedule",
    [
        LinearAnnealing(annealing_iterations=2000, k0=0.7),
        ConstantGain(k=0.3),
        CosineAnnealing(annealing_iterations=500, k0=1.0, k_final=0.1),
        ExponentialDecay(half_life_iterations=250.0, k0=1.0, zero_after=4000),
    ],
)
def test_round_trip_through_name(schedule):
    rebuilt = schedule_from_name(schedule.name, **dataclasses.asdict(schedule))
    assert rebuilt == schedule
    assert type(rebuilt) is type(schedule)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(schedule, "k0", 5.0)  # noqa: B010


def test_registry_names():
    assert set(SCHEDULES) == {"linear", "constant", "cosine", "exponential"}


def test_unknown_name_lists_valid_names():
    with pytest.raises(UnknownNameError) as info:
        schedule_from_name("lineer", annealing_iterations=10)
    assert "linear" in str(info.value)
    assert info.value.valid_names == sorted(SCHEDULES)
    assert isinstance(info.value, KeyError)


def test_unknown_parameter_and_missing_parameter():
    with pytest.raises(UnknownNameError) as info:
        schedule_from_name("linear", annealing_iterations=10, k_0=1.0)
    assert info.value.name == "k_0"
    assert "k0" in info.value.valid_names
    with pytest.raises(InvalidValueError) as missing:
        schedule_from_name("linear", k0=1.0)
    assert missing.value.field == "annealing_iterations"


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: LinearAnnealing(annealing_iterations=0), "annealing_iterations"),
        (lambda: LinearAnnealing(annealing_iterations=10.5), "annealing_iterations"),  # type: ignore[arg-type]
        (lambda: LinearAnnealing(annealing_iterations=10, k0=-1.0), "k0"),
        (lambda: ConstantGain(k=float("nan")), "k"),
        (lambda: CosineAnnealing(annealing_iterations=10, k0=0.5, k_final=0.6), "k_final"),
        (lambda: ExponentialDecay(half_life_iterations=0.0), "half_life_iterations"),
        (lambda: ExponentialDecay(half_life_iterations=10.0, zero_after=0), "zero_after"),
    ],
)
def test_invalid_parameters_raise_typed_errors(build, field):
    with pytest.raises(InvalidValueError) as info:
        build()
    assert info.value.field == field


def test_negative_iteration_raises():
    with pytest.raises(InvalidValueError) as info:
        LinearAnnealing(annealing_iterations=10)(-1)
    assert info.value.field == "n"


def test_numpy_integer_iterations_accepted():
    s = LinearAnnealing(annealing_iterations=np.int64(100))  # type: ignore[arg-type]
    assert s(np.int64(50)) == pytest.approx(0.5)  # type: ignore[arg-type]
