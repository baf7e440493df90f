"""Bag playback schedules without ROS: timed offsets with shortened gaps, keep-up pacing on answers."""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.playback import AnswerPacing, due_until, matchable_stamps, playback_offsets_ns

S = 10**9


def test_offsets_shorten_long_gaps_only():
    times = [0, S, 2 * S, 3602 * S, 3603 * S]
    assert playback_offsets_ns(times, 0.0).tolist() == [0, S, 2 * S, 3602 * S, 3603 * S]
    assert playback_offsets_ns(times, 5.0).tolist() == [0, S, 2 * S, 7 * S, 8 * S]


def test_due_until_counts_the_messages_due_at_the_rate():
    offsets = playback_offsets_ns([0, S, 2 * S, 3 * S], 0.0)
    assert due_until(offsets, 0, 0.0, rate=1.0) == 1  # the first message is due at once
    assert due_until(offsets, 1, 0.25, rate=4.0) == 2  # 0.25 s at 4x is 1 s of bag time
    assert due_until(offsets, 2, 10.0, rate=1.0) == 4


def test_stamps_that_go_back_cannot_be_matched():
    assert matchable_stamps([1, 2, 2, 5]).tolist() == [1, 2, 2, 5]
    assert matchable_stamps([1, 3, 2]) is None


def test_an_answer_covers_every_source_message_up_to_its_stamp():
    pacing = AnswerPacing(max_in_flight=2, timeout_s=60.0, source_stamps_ns=np.array([10, 20, 30, 40]))
    pacing.sent = 2
    assert not pacing.may_send(now=0.0)
    pacing.on_answer(25, now=0.1)  # answers the messages stamped 10 and 20
    assert pacing.answered == 2 and pacing.may_send(now=0.2)
    pacing.sent = 4
    pacing.on_answer(40, now=0.3)
    assert pacing.settled(now=0.4)


def test_answers_without_stamps_are_counted_and_silence_lets_one_more_go():
    pacing = AnswerPacing(max_in_flight=1, timeout_s=1.0)
    pacing.sent = 1
    pacing.on_answer(None, now=0.0)
    assert pacing.answered == 1
    pacing.sent = 2
    assert not pacing.may_send(now=0.5)
    assert not pacing.settled(now=0.5)
    assert pacing.may_send(now=1.6)  # no answer for longer than timeout_s
    assert pacing.answered == 2
