"""The transducer averager: a low-pass with time constant τ that never creates or loses water."""

from __future__ import annotations

import math

import numpy as np
import pytest

from catchwater_sim.flow import InvalidInflow, TransducerAverage


def test_counted_water_is_either_released_or_held():
    rng = np.random.default_rng(3)
    average = TransducerAverage(tau_s=0.7)
    counted = released = 0.0
    for _ in range(500):
        dt = float(rng.uniform(1e-3, 0.2))
        volumes = {pid: float(rng.choice([0.0, 1.25e-4 * rng.integers(1, 5)])) for pid in (4, 9)}
        rates = average.step(dt, volumes)
        counted += sum(volumes.values())
        released += sum(r * dt for r in rates.values())
    assert math.isclose(counted, released + average.total_held, rel_tol=1e-12)


def test_a_step_in_the_count_shows_63_percent_after_one_time_constant():
    tau, dt, q = 1.0, 1e-3, 0.002
    average = TransducerAverage(tau)
    rate = 0.0
    for _ in range(round(tau / dt)):
        rate = average.step(dt, {1: q * dt})[1]
    assert rate == pytest.approx(q * (1 - math.exp(-1)), rel=1e-9)
    for _ in range(round(30 * tau / dt)):
        rate = average.step(dt, {1: q * dt})[1]
    assert rate == pytest.approx(q, rel=1e-9)


def test_zero_time_constant_passes_counts_straight_on():
    average = TransducerAverage(0.0)
    assert average.step(0.5, {2: 0.01}) == {2: 0.02}
    assert average.total_held == 0.0


def test_removed_catchers_give_back_what_they_held():
    average = TransducerAverage(1.0)
    average.step(0.1, {1: 0.01, 2: 0.02})
    held = average.held
    assert average.retain([1]) == {2: held[2]}
    assert set(average.held) == {1}


@pytest.mark.parametrize(("dt", "counted"), [(0.0, {}), (math.inf, {}), (0.1, {1: -1e-6}), (0.1, {1: math.nan})])
def test_bad_steps_are_refused(dt, counted):
    with pytest.raises(InvalidInflow):
        TransducerAverage(1.0).step(dt, counted)


@pytest.mark.parametrize("tau", [-1.0, math.nan, "1"])
def test_bad_time_constants_are_refused(tau):
    with pytest.raises(ValueError, match="time constant"):
        TransducerAverage(tau)
