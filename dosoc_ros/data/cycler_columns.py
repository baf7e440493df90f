"""What a cycler's state and step columns say that its current and time columns do not.

Maccor writes its current unsigned (``Amps``) beside a ``State`` (or ``MD``) column: ``C`` charge,
``D`` discharge, ``R`` rest. Where the current is written without its sign (its charge and its
discharge rows where current flows, beyond :data:`REST_CURRENT_A`, alike never negative but for a
stray :data:`CONTRADICTION_SHARE`), the state gives the sign: ``D`` positive (the core's
convention), ``C`` negative, ``R`` the current as written (about zero). A state that is none of
these (Maccor's ``O``, other) or empty on a row where current flows stops the read with an error
naming the column and its values: that row's sign cannot be known, and a guess would count its
charge the wrong way for the rest of the record, which a BMS engineer would rather fix in the file
than find in the SOC; at rest the sign does not matter and the current is taken as written. Where
the current has signs the state changes nothing, and a warning says so where it contradicts them
on more than :data:`CONTRADICTION_SHARE` of the rows where current flows. A state column with no
charge or discharge where current flows (another logger's numeric state) is ignored.

Neware (and some Arbin) exports write a step's own time, restarting at every step, beside a step
index. Where that is the time read (:data:`~.csv_header.TIME_RANKS`: no test time and no clock),
the steps are joined into one running time: where the step changes and the time falls back, the
new step starts one sample period (the median interval within steps of the file's first
:data:`MEDIAN_ROWS` rows) after the last sample of the step before. Without a step index a time
that falls back cuts the file into records (:class:`~.csv_table.TimeResets`), and a warning says
how to give a continuous time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dosoc_ros.data.csv_header import MISSING_TOKENS
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.files import FileFormatError

#: The sign each state gives an unsigned current (rest: the current as written), by its text in
#: lower case: Maccor's letters, and the words.
DISCHARGE, CHARGE, REST = 1.0, -1.0, 0.0
STATES = {"d": DISCHARGE, "discharge": DISCHARGE, "c": CHARGE, "charge": CHARGE, "r": REST, "rest": REST}
#: The code of the first state text not in :data:`STATES`; each other text takes the next.
UNKNOWN = 2.0
#: Largest |current| (A) read as rest: where it flows no more, its sign does not matter.
REST_CURRENT_A = 1e-3
#: Share of the rows in charge or discharge, with a signed current, whose sign may contradict the state
#: before a warning says so.
CONTRADICTION_SHARE = 0.1
#: Rows at the start of a file whose intervals within steps give the sample period of a step clock.
MEDIAN_ROWS = 4096


class StateCodes:
    """The texts of a state column as floats, so that they travel in a block of numbers: the sign of
    :data:`STATES`, NaN for an empty or missing field, and :data:`UNKNOWN` on for other texts
    (each its own code, kept in ``unknown`` to name it)."""

    def __init__(self) -> None:
        self.unknown: dict[str, float] = {}

    def __call__(self, text: str) -> float:
        key = text.strip().lower()
        if key in STATES:
            return STATES[key]
        if key in MISSING_TOKENS:
            return math.nan
        return self.unknown.setdefault(text.strip(), UNKNOWN + len(self.unknown))

    def texts(self, codes: list[float]) -> list[str]:
        """The texts of unknown ``codes``."""
        return [text for text, code in self.unknown.items() if code in codes]


@dataclass
class StateTally:
    """Counts over a file's rows, a block at a time, that decide what its state column does: rows
    in charge or discharge with current flowing, those of each written below minus
    :data:`REST_CURRENT_A` (a signed column has its charge rows so), those whose sign contradicts
    the state, and flowing rows of each unknown state (by code) or of none (an empty field)."""

    stated: int = 0
    charged: int = 0
    charge_negative: int = 0
    discharge_negative: int = 0
    against: int = 0
    blank: int = 0
    unknown: dict[float, int] = field(default_factory=dict)

    def add(self, written_a: np.ndarray, state: np.ndarray, current_sign: float) -> None:
        """Take in a block's current as the file writes it and its state codes (``current_sign``:
        the :class:`~.csv_table.ReadOptions`' sign, which the contradiction is judged after)."""
        flowing = np.abs(written_a) > REST_CURRENT_A
        negative = written_a < -REST_CURRENT_A
        charge, discharge = flowing & (state == CHARGE), flowing & (state == DISCHARGE)
        self.stated += int(np.count_nonzero(charge | discharge))
        self.charged += int(np.count_nonzero(charge))
        self.charge_negative += int(np.count_nonzero(charge & negative))
        self.discharge_negative += int(np.count_nonzero(discharge & negative))
        self.against += int(
            np.count_nonzero((charge | discharge) & (np.sign(current_sign * written_a) != state))
        )
        self.blank += int(np.count_nonzero(flowing & np.isnan(state)))
        codes, counts = np.unique(state[flowing & (state >= UNKNOWN)], return_counts=True)
        for code, count in zip(codes.tolist(), counts.tolist(), strict=True):
            self.unknown[code] = self.unknown.get(code, 0) + count

    @property
    def unsigned(self) -> bool:
        """Whether the current is written without its sign: its charge and its discharge rows alike
        (all but :data:`CONTRADICTION_SHARE` of each) never below zero. A stray negative rest or
        noise row does not make it signed; a signed column has its charge rows negative."""
        discharged = self.stated - self.charged
        return (
            self.stated > 0
            and self.charge_negative <= CONTRADICTION_SHARE * self.charged
            and self.discharge_negative <= CONTRADICTION_SHARE * discharged
        )


def signed_by_state(current_a: np.ndarray, state: np.ndarray) -> np.ndarray:
    """The current signed by the state: discharge positive, charge negative, any other as it is."""
    magnitude = np.abs(current_a)
    return np.where(state == DISCHARGE, magnitude, np.where(state == CHARGE, -magnitude, current_a))


def states_sign(tally: StateTally, codes: StateCodes, cells: dict[str, str], path: str) -> bool:
    """Whether the state column signs the current (the module's rule); a state that cannot be
    signed on a flowing row of an unsigned current raises ``FileFormatError`` naming the column
    and its values (``cells``: the header cell of each project column)."""
    if not tally.unsigned:
        return False
    if tally.blank:
        raise FileFormatError(
            f"input {path}: column {cells['state']} is empty on {tally.blank} row(s) where current flows "
            f"(|{cells['current_a']}| above {1000 * REST_CURRENT_A:g} mA), and {cells['current_a']} has no "
            "sign, so the sign of those rows is unknown; give the current its sign (positive on "
            "discharge), or a state of C, D or R on those rows"
        )
    if tally.unknown:
        texts = codes.texts(list(tally.unknown))
        raise FileFormatError(
            f"input {path}: column {cells['state']} says {texts} on {sum(tally.unknown.values())} row(s) "
            f"where current flows (|{cells['current_a']}| above {1000 * REST_CURRENT_A:g} mA): neither C "
            f"(charge), D (discharge) nor R (rest), and {cells['current_a']} has no sign, so the sign of "
            "those rows is unknown; give the current its sign (positive on discharge), or a state of C, "
            "D or R on those rows"
        )
    return True


def state_note(tally: StateTally, cells: dict[str, str], current_sign: float) -> str:
    """What signing the current by the state did."""
    option = "; --current-positive charge does not apply to it" if current_sign != 1.0 else ""
    return (
        f"current column {cells['current_a']} has no sign (its charge rows are not negative): "
        f"column {cells['state']} "
        f"gives it, C (charge) negative and D (discharge) positive, R as written "
        f"({tally.charged} of the {tally.stated} row(s) where current flows are in charge){option}"
    )


def contradiction_note(tally: StateTally, cells: dict[str, str], current_sign: float) -> str | None:
    """Where a signed current contradicts the state on more than :data:`CONTRADICTION_SHARE` of the
    rows in charge or discharge, what that means (the state flips nothing); None otherwise."""
    if not tally.stated or tally.against <= CONTRADICTION_SHARE * tally.stated:
        return None
    hint = ""
    if tally.against > (1.0 - CONTRADICTION_SHARE) * tally.stated:
        hint = (
            ": the file counts charge positive? --current-positive charge reads it so"
            if current_sign == 1.0
            else ": the file counts discharge positive? leave out --current-positive charge"
        )
    return (
        f"column {cells['state']} contradicts the sign of {cells['current_a']} on {tally.against} of "
        f"{tally.stated} row(s) where current flows (C charge, D discharge; current_a is positive on "
        f"discharge); the current is read with its own sign{hint}"
    )


class StepClock:
    """A step's own time (restarting at each step) as one running time, a block at a time: where
    the step index changes and the time falls back, every later time moves on by what it fell
    back plus one sample period (``period_s``: the median interval within steps of the first
    block's first :data:`MEDIAN_ROWS` rows, 0 where it has none). ``joined`` counts the restarts.
    Only a time that falls back at half the step changes or more of the first block that has any
    is a step's; a test's time is left as it is, so a second test joined on cuts a new record.
    The offsets add in file order, so any blocking of the file gives the same times. A time that
    does not fall back at a step change is left as it is (a test's time logged twice at the change
    is no restart), so a step of one row at 0 s followed by another at 0 s is not joined: its
    successor's first row is skipped as not increasing."""

    def __init__(self) -> None:
        self.last_time_s = math.nan
        self.last_step = math.nan
        self.offset_s = 0.0
        self.period_s: float | None = None
        self.joined = 0
        #: Whether the time restarts at the steps: decided at the first block with a step change.
        self.per_step: bool | None = None

    def __call__(self, time_s: np.ndarray, step: np.ndarray) -> np.ndarray:
        """The running time of a block's ``time_s`` and step index (NaN stays NaN)."""
        if self.period_s is None:
            self.period_s = median_interval(time_s[:MEDIAN_ROWS], step[:MEDIAN_ROWS])
        previous_s = _previous_finite(time_s, self.last_time_s)
        previous_step = _previous_finite(step, self.last_step)
        change = np.isfinite(step) & np.isfinite(previous_step) & (step != previous_step)
        restart = change & (time_s < previous_s)
        if self.per_step is None and change.any():
            # A test's own time beside a step index falls back at one change in many (a second test
            # joined on), a step's time at nearly every one: only that is joined.
            self.per_step = 2 * np.count_nonzero(restart) >= np.count_nonzero(change)
        if not self.per_step:
            restart[:] = False
        jumps = np.where(restart, previous_s - time_s + self.period_s, 0.0)
        offsets = np.cumsum(np.r_[self.offset_s, jumps])[1:]
        self.joined += int(np.count_nonzero(restart))
        self.last_time_s, self.last_step = (
            _last_finite(time_s, self.last_time_s),
            _last_finite(step, self.last_step),
        )
        self.offset_s = float(offsets[-1]) if len(offsets) else self.offset_s
        return time_s + offsets

    def note(self, cells: dict[str, str]) -> str | None:
        """What joining the steps did, or None where no step restarted the time."""
        if not self.joined:
            return None
        period = (
            f"one sample period ({self.period_s:g} s, the median interval) after"
            if self.period_s
            else "at the time of (no interval within a step gives a sample period; the step's first row is "
            "skipped as not increasing)"
        )
        return (
            f"time column {cells['time_s']} restarts at each step (column {cells['step']}): read as one "
            f"running time, each of {self.joined} step(s) starting {period} the last sample of the step "
            "before"
        )


def median_interval(time_s: np.ndarray, step: np.ndarray) -> float:
    """The median positive interval between rows of one step (0 where there is none)."""
    interval = np.diff(time_s)
    within = (step[1:] == step[:-1]) & (interval > 0.0)
    return float(np.median(interval[within])) if within.any() else 0.0


def _previous_finite(values: np.ndarray, last: float) -> np.ndarray:
    """For each element, the last finite value before it (``last``: the one before the block)."""
    filled = np.r_[last, values]
    latest = np.maximum.accumulate(np.where(np.isfinite(filled), np.arange(len(filled)), 0))
    return filled[latest][:-1]


def _last_finite(values: np.ndarray, last: float) -> float:
    finite = values[np.isfinite(values)]
    return float(finite[-1]) if len(finite) else last


def restart_note(restarts: int, cells: dict[str, str]) -> str | None:
    """Where the time fell back and the file was cut into records, what that means and how to give
    one running time instead; None where it never fell back."""
    if not restarts:
        return None
    step = "" if "step" in cells else ", or the step index (Step, Step_Index) beside it"
    return (
        f"time column {cells['time_s']} falls back by more than {MAX_DT_S:g} s {restarts} time(s): the "
        f"file is read as {restarts + 1} records, each starting from its first sample's OCV as a new test "
        f"does; if {cells['time_s']} is a step's time (restarting at each step), give the test's time "
        f"(Total Time, Test_Time(s)) or a date-time (Realtime, Date_Time){step}, so that the steps "
        "run on as one record"
    )
