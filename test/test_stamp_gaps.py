"""StampGapMonitor: lost and late samples from stamps alone, learned or given period, record breaks."""

from __future__ import annotations

import pytest

from dosoc_ros.data.stamp_gaps import LEARN_INTERVALS, StampGapMonitor

MS = 1_000_000


def feed(monitor: StampGapMonitor, indices, period_ns: int = 10 * MS, t0_ns: int = 5_000 * MS) -> None:
    for k in indices:
        monitor.add(t0_ns + k * period_ns)


def test_a_complete_stream_has_no_loss():
    monitor = StampGapMonitor()
    feed(monitor, range(100))
    assert (monitor.lost, monitor.late, monitor.received) == (0, 0, 100)
    assert monitor.period_ns == 10 * MS


def test_holes_count_the_missing_samples_with_a_learned_period():
    monitor = StampGapMonitor()
    kept = [k for k in range(200) if k % 10 not in (3, 4, 5)]  # 3 of every 10 lost
    feed(monitor, kept)
    assert monitor.lost == 200 - len(kept) == 60
    assert monitor.loss_fraction_in_period == pytest.approx(monitor.lost / (monitor.lost + len(kept)))


def test_holes_during_learning_are_counted_once_the_period_is_known():
    monitor = StampGapMonitor()
    feed(monitor, [0, 1, 2, 5, 6, 7, 8, 9, 10, 11])  # 3, 4 lost among the first intervals
    assert monitor.period_ns == 10 * MS and monitor.lost == 2


def test_a_given_period_needs_no_learning():
    monitor = StampGapMonitor(expected_period_ns=10 * MS)
    feed(monitor, [0, 4])
    assert monitor.lost == 3


def test_jitter_below_the_gap_factor_is_not_loss():
    monitor = StampGapMonitor(expected_period_ns=10 * MS)
    for t_ms in (0, 14, 20, 34, 40):  # intervals 14, 6, 14, 6 ms
        monitor.add(t_ms * MS)
    assert monitor.lost == 0


def test_late_and_repeated_stamps():
    monitor = StampGapMonitor(expected_period_ns=10 * MS)
    feed(monitor, [0, 1, 2, 4, 3, 4, 5])
    assert monitor.late == 2  # 3 after 4, and 4 again
    assert monitor.lost == 1  # the hole 3 left, counted when 4 arrived


def test_record_breaks_are_not_loss_and_the_period_is_learned_again():
    monitor = StampGapMonitor(record_gap_ns=600_000 * MS)
    feed(monitor, range(20), period_ns=18_700 * MS)
    first = monitor.period_ns
    feed(monitor, range(20), period_ns=9_400 * MS, t0_ns=5_000_000 * MS)  # an hour later, sampled faster
    assert monitor.lost == 0 and first == 18_700 * MS and monitor.period_ns == 9_400 * MS
    monitor.add(5_000_000 * MS + 21 * 9_400 * MS)
    assert monitor.lost == 1


def test_new_record_flag_skips_the_hole_before_it():
    monitor = StampGapMonitor(expected_period_ns=10 * MS)
    feed(monitor, range(5))
    monitor.add(5_000 * MS + 50 * 10 * MS, new_record=True)
    assert monitor.lost == 0


def test_period_counts_restart_and_totals_stay():
    monitor = StampGapMonitor(expected_period_ns=10 * MS)
    feed(monitor, [0, 3])
    assert monitor.lost_in_period == 2 and monitor.values()["lost_this_period"] == 2
    monitor.next_period()
    feed(monitor, [4, 5])
    assert monitor.lost_in_period == 0 and monitor.lost == 2 and monitor.loss_fraction_in_period == 0.0
    assert monitor.values()["expected_period_s"] == pytest.approx(0.01)


def test_learning_is_reported_and_a_negative_period_refused():
    monitor = StampGapMonitor()
    feed(monitor, range(LEARN_INTERVALS))  # one interval short of learning
    assert monitor.values()["expected_period_s"] == "learning"
    with pytest.raises(ValueError, match="expected_period_ns"):
        StampGapMonitor(expected_period_ns=-1)
