"""Real-time clock logic with an injected fake clock; no verdict depends on wall-clock time."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest

from telelocomotion.runtime.clock import (
    FakeTimeSource,
    MonotonicTimeSource,
    RealtimeClock,
    gc_paused,
    realtime_scheduling,
    session_sequence_start,
)

P = 1_000_000  # 1 ms in ns


def make(read_cost_ns=1_000, overshoot_ns=0, **kw):
    src = FakeTimeSource(
        start_ns=10 * P, read_cost_ns=read_cost_ns, sleep_overshoot_ns=overshoot_ns
    )
    return RealtimeClock(0.001, source=src, **kw), src


def test_deadlines_are_absolute_and_do_not_drift():
    clock, src = make()
    t0 = clock.start()
    for k in range(1, 501):
        tick = clock.wait()
        assert tick.index == k and tick.deadline_ns == t0 + k * P
        assert 0 <= tick.lateness_ns <= src.read_cost_ns
        src.advance(300_000)  # 0.3 ms of work
    assert clock.ticks == 500 and clock.missed == 0 and clock.skipped == 0


def test_sleeps_until_spin_margin_then_spins():
    clock, src = make(spin_s=0.0002)
    clock.start()
    clock.wait()
    # One sleep, ending 200 us before the deadline; the rest is spinning on now_ns().
    assert len(src.sleeps) == 1
    assert src.sleeps[0] == pytest.approx(P - 200_000, abs=2 * src.read_cost_ns)
    clock2, src2 = make(spin_s=0.0)
    clock2.start()
    clock2.wait()
    assert src2.sleeps[0] == pytest.approx(P, abs=2 * src2.read_cost_ns)


def test_no_sleep_when_inside_the_spin_window():
    clock, src = make(spin_s=0.0005)
    clock.start()
    src.advance(700_000)
    clock.wait()
    assert src.sleeps == []


def test_compute_time_is_the_previous_ticks_work():
    clock, src = make()
    clock.start()
    first = clock.wait()
    assert first.compute_ns == 0
    src.advance(420_000)
    second = clock.wait()
    assert second.compute_ns == pytest.approx(420_000, abs=2 * src.read_cost_ns)


def test_overrun_skips_past_deadlines_and_counts_them_missed():
    clock, src = make()
    t0 = clock.start()
    clock.wait()  # deadline 1
    src.advance(3_500_000)  # the tick's work takes 3.5 periods
    late = clock.wait()
    # Now ~t0 + 4.5 ms: deadlines 2 and 3 are skipped, deadline 4 runs at once, 0.5 ms late.
    assert late.skipped == 2 and late.index == 4
    assert late.lateness_ns == pytest.approx(500_000, abs=5 * src.read_cost_ns)
    assert clock.skipped == 2 and clock.missed == 2
    nxt = clock.wait()
    assert nxt.index == 5 and nxt.deadline_ns == t0 + 5 * P and nxt.lateness_ns < 5_000


def test_late_wake_beyond_threshold_is_a_miss():
    clock, _src = make(overshoot_ns=400_000, miss_threshold_s=0.0001, spin_s=0.0)
    clock.start()
    for _ in range(10):
        tick = clock.wait()
        assert tick.lateness_ns >= 400_000
    assert clock.missed == 10 and clock.skipped == 0
    lenient, _ = make(overshoot_ns=400_000, spin_s=0.0)  # threshold: one period
    lenient.start()
    for _ in range(10):
        lenient.wait()
    assert lenient.missed == 0


def test_spin_absorbs_sleep_overshoot_smaller_than_the_margin():
    clock, src = make(overshoot_ns=150_000, spin_s=0.0002)
    clock.start()
    for _ in range(20):
        assert clock.wait().lateness_ns <= src.read_cost_ns


def test_stats_percentiles_and_ring_buffer():
    clock, src = make(history=100)
    clock.start()
    for k in range(250):
        clock.wait()
        src.advance(k * 1_000)
    s = clock.stats()
    assert s.ticks == 250 and len(clock.lateness_ns()) == 100
    comp = clock.compute_ns()
    assert np.all(np.diff(comp) > 0)  # oldest first: the last 100 ticks' growing work
    assert s.compute_max_s == pytest.approx(248 * 1e-6, abs=5e-6)
    assert s.lateness_p50_s <= s.lateness_p99_s <= s.lateness_p999_s <= s.lateness_max_s
    assert "p99.9" in s.format()


def test_stats_before_any_tick_and_wait_before_start():
    clock, _ = make()
    assert clock.stats().ticks == 0
    with pytest.raises(RuntimeError, match="start"):
        clock.wait()


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"period_s": 0.0}, "period_s"),
        ({"period_s": 0.001, "spin_s": 0.002}, "spin_s"),
        ({"period_s": 0.001, "spin_s": -1.0}, "spin_s"),
        ({"period_s": 0.001, "miss_threshold_s": 0.0}, "miss_threshold_s"),
        ({"period_s": 0.001, "history": 0}, "history"),
    ],
)
def test_configuration_errors_name_the_argument(kw, name):
    with pytest.raises(ValueError, match=name):
        RealtimeClock(**kw)
    with pytest.raises(ValueError, match="read_cost_ns"):
        FakeTimeSource(read_cost_ns=0)


def test_gc_paused_disables_and_freezes_then_restores():
    assert gc.isenabled()
    with gc_paused():
        assert not gc.isenabled()
        assert gc.get_freeze_count() > 0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.disable()
    try:
        with gc_paused():
            pass
        assert not gc.isenabled()  # it was off before: left off
    finally:
        gc.enable()


def test_realtime_scheduling_reports_and_restores():
    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no affinity API on this platform")
    before_aff = os.sched_getaffinity(0)
    before_policy = os.sched_getscheduler(0)
    one = {min(before_aff)}
    with realtime_scheduling(priority=10, cpus=one) as report:
        assert report.messages
        assert report.affinity == frozenset(one)
        if not report.fifo:
            assert any("SCHED_FIFO" in m for m in report.messages)
        else:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
    assert os.sched_getaffinity(0) == before_aff
    assert os.sched_getscheduler(0) == before_policy


def test_realtime_scheduling_argument_errors():
    if not hasattr(os, "sched_setscheduler"):
        pytest.skip("no scheduler API on this platform")
    with pytest.raises(ValueError, match="priority"), realtime_scheduling(priority=1000):
        pass
    with pytest.raises(ValueError, match="cpus"), realtime_scheduling(cpus=[]):
        pass


def test_real_time_source_moves_forward_and_session_start_is_u64():
    src = MonotonicTimeSource()
    a = src.now_ns()
    src.sleep_ns(0)
    assert src.now_ns() >= a
    assert 0 < session_sequence_start() < 2**64
