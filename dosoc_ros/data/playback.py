"""When a bag player sends each recorded message, free of ROS so it is tested on its own.

- Timed pacing (:func:`playback_offsets_ns`, :func:`due_until`): a message is due once the
  playback clock, running ``rate`` times faster than the wall clock, reaches its log time
  after the first message; gaps longer than ``max_gap_s`` (NASA cycles rest for hours) are
  shortened to it.
- Keep-up pacing on answers (:class:`AnswerPacing`): at most ``max_in_flight`` messages of
  the paced source topic are ahead of the answers a downstream topic gave. When both topics
  carry header stamps, an answer stamped t answers every source message stamped up to t, so
  a sample dropped downstream costs nothing; otherwise answers are counted. A silence of
  ``timeout_s`` lets one more message go, so a stalled chain slows the player but never
  hangs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.units import NS_PER_S


def playback_offsets_ns(log_times_ns: list[int], max_gap_s: float) -> np.ndarray:
    """When each message is due, in bag time from the first; gaps above ``max_gap_s`` (> 0) shortened."""
    gaps = np.diff(np.asarray(log_times_ns, dtype=np.int64), prepend=log_times_ns[:1])
    if max_gap_s > 0:
        gaps = np.minimum(gaps, round(max_gap_s * NS_PER_S))
    return np.cumsum(gaps)


def due_until(offsets_ns: np.ndarray, next_index: int, elapsed_s: float, rate: float) -> int:
    """The index after the last message due ``elapsed_s`` wall seconds into playback at ``rate``."""
    elapsed_ns = elapsed_s * rate * NS_PER_S
    end = next_index
    while end < len(offsets_ns) and offsets_ns[end] <= elapsed_ns:
        end += 1
    return end


def matchable_stamps(stamps_ns: list[int]) -> np.ndarray | None:
    """The source messages' stamps if answers can be matched to them (stamps never go back)."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return stamps if np.all(np.diff(stamps) >= 0) else None


@dataclass
class AnswerPacing:
    """How far the paced source topic may run ahead of the answers (times: monotonic seconds).

    ``source_stamps_ns``: the stamps of the source messages in sending order, to match
    answers by stamp (:func:`matchable_stamps`); ``None`` counts answers instead.
    """

    max_in_flight: int
    timeout_s: float
    source_stamps_ns: np.ndarray | None = None
    sent: int = 0
    answered: int = 0
    last_progress: float = 0.0

    def on_answer(self, stamp_ns: int | None, now: float) -> None:
        """An answer arrived (with its header stamp, when answers are matched by stamp)."""
        if self.source_stamps_ns is None or stamp_ns is None:
            self.answered = min(self.sent, self.answered + 1)
        else:
            covered = int(np.searchsorted(self.source_stamps_ns[: self.sent], stamp_ns, side="right"))
            self.answered = max(self.answered, covered)
        self.last_progress = now

    def may_send(self, now: float) -> bool:
        """Whether one more source message may go now; a silence of ``timeout_s`` counts as an answer."""
        if now - self.last_progress > self.timeout_s:
            self.answered = min(self.sent, self.answered + 1)
            self.last_progress = now
        return self.sent - self.answered < self.max_in_flight

    def settled(self, now: float) -> bool:
        """Every sent message is answered, or no answer came for ``timeout_s``."""
        return self.answered >= self.sent or now - self.last_progress > self.timeout_s
