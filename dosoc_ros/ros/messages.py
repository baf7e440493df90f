"""Conversions between ROS messages and the core's arrays: the one place the current sign flips.

``sensor_msgs/BatteryState.current`` is negative on discharge (REP/message definition); the
core is positive on discharge. :func:`current_to_ros` and :func:`current_from_ros` are the
only functions that flip it, and every node goes through them.

Cells: a message with an empty ``cell_voltage`` is one cell (``voltage``, ``temperature``);
a pack message lists one entry per cell in ``cell_voltage`` / ``cell_temperature`` and all
cells carry the pack current (series string). Arrays returned here always have one entry
per cell, so the nodes stay vectorised over cells. Fields a source does not measure are NaN.

Stamps travel as integer nanoseconds inside the nodes, so intervals between samples are
exact.
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from dosoc_ros.data.charge_status import IDLE_CURRENT_A
from dosoc_ros.units import NS_PER_S


def current_to_ros(current_a: np.ndarray | float) -> np.ndarray | float:
    """Core current (positive on discharge) to the BatteryState convention (negative on discharge)."""
    return -current_a


def current_from_ros(current_ros_a: np.ndarray | float) -> np.ndarray | float:
    """BatteryState current (negative on discharge) to the core convention (positive on discharge)."""
    return -current_ros_a


def float64_field(values: np.ndarray | list[float]) -> array.array:
    """``values`` as the ``array.array('d')`` a ``float64[]`` field holds.

    Given one directly, the generated setter keeps it; given a numpy array, it converts the
    values one by one (about 100 us for a 96-cell table, 1 us this way).
    """
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def float32_field(values: np.ndarray | list[float]) -> array.array:
    """``values`` as the ``array.array('f')`` a ``float32[]`` field holds (``cell_voltage``), each
    rounded to float32 as the setter rounds a list (beyond float32's range: infinite)."""
    with np.errstate(over="ignore"):
        return array.array("f", np.ascontiguousarray(values, dtype=np.float32).tobytes())


def stamp_to_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(stamp_ns: int) -> Time:
    """Integer nanoseconds (>= 0) as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def seconds_to_ns(time_s: float) -> int:
    """Float seconds to integer nanoseconds, rounded to the nearest nanosecond."""
    return round(time_s * NS_PER_S)


def power_supply_status(current_a: float) -> int:
    """BatteryState status from a core-sign current: discharging, charging or not charging."""
    if not math.isfinite(current_a):
        return BatteryState.POWER_SUPPLY_STATUS_UNKNOWN
    if current_a > IDLE_CURRENT_A:
        return BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    if current_a < -IDLE_CURRENT_A:
        return BatteryState.POWER_SUPPLY_STATUS_CHARGING
    return BatteryState.POWER_SUPPLY_STATUS_NOT_CHARGING


@dataclass(frozen=True)
class Measurement:
    """One measurement as core arrays, one entry per cell (current positive on discharge).

    ``full`` marks cells whose source reports POWER_SUPPLY_STATUS_FULL (known full: the
    charger terminated). ``pack_voltage_v`` and ``pack_temperature_c`` are the message's
    own ``voltage`` and ``temperature`` (for a pack: the string voltage and its sensor).
    ``assumed_temperatures`` counts the cells whose temperature the message left unmeasured
    (NaN) and the reader assumed.
    """

    stamp_ns: int
    current_a: np.ndarray
    voltage_v: np.ndarray
    temperature_c: np.ndarray
    full: np.ndarray
    pack_voltage_v: float
    pack_temperature_c: float
    assumed_temperatures: int = 0

    @property
    def n_cells(self) -> int:
        return len(self.voltage_v)


#: Why a measurement with a zero ``header.stamp`` is refused.
UNSTAMPED = "header.stamp is zero: stamp each measurement with its sample time (e.g. node.get_clock().now())"


def measurement_from_msg(
    msg: BatteryState, fallback_temperature_c: float | np.ndarray | None = None
) -> Measurement:
    """Read a BatteryState; a pack message (``cell_voltage`` set) gives one entry per cell.

    A temperature the message leaves unmeasured (NaN, as BatteryState allows: a BMS without a
    sensor, or a sensor's dropout) reads as ``fallback_temperature_c`` (one value, or one per
    cell) when one is given, and is counted in ``assumed_temperatures``; without one it stays
    NaN (and the screen refuses the sample).

    Raises ``ValueError`` naming the problem when ``cell_temperature`` and ``cell_voltage``
    disagree in length, or when ``header.stamp`` is zero (a publisher that does not stamp its
    messages: every sample after the first would read as not later than the one before).
    """
    current = float(current_from_ros(msg.current))
    full = msg.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_FULL
    stamp_ns = stamp_to_ns(msg.header.stamp)
    if stamp_ns == 0:
        raise ValueError(UNSTAMPED)
    pack_v, pack_t = float(msg.voltage), float(msg.temperature)
    if len(msg.cell_voltage) == 0:  # one cell: one-element arrays, built directly (np.full is slower)
        assumed = int(pack_t != pack_t and fallback_temperature_c is not None)  # NaN, on floats
        cell_t = fallback_temperature_c if assumed else pack_t
        one = (np.array([current]), np.array([pack_v]), np.array([cell_t]), np.array([full]))
        return Measurement(stamp_ns, *one, pack_v, pack_t, assumed)
    voltage = np.asarray(msg.cell_voltage, dtype=np.float64)
    if len(msg.cell_temperature) == 0:
        temperature = np.full(len(voltage), pack_t)
    elif len(msg.cell_temperature) == len(voltage):
        temperature = np.asarray(msg.cell_temperature, dtype=np.float64)
    else:
        raise ValueError(
            f"cell_temperature has {len(msg.cell_temperature)} entries, cell_voltage {len(voltage)}"
        )
    n = len(voltage)
    unmeasured = np.isnan(temperature) if fallback_temperature_c is not None else np.zeros(n, dtype=bool)
    if unmeasured.any():
        temperature = np.where(unmeasured, fallback_temperature_c, temperature)
    return Measurement(
        stamp_ns,
        np.full(n, current),
        voltage,
        temperature,
        np.full(n, full),
        pack_v,
        pack_t,
        int(np.count_nonzero(unmeasured)),
    )


def measurement_to_msg(
    stamp_ns: int,
    current_a: float,
    voltage_v: float,
    temperature_c: float,
    frame_id: str = "",
    full: bool = False,
) -> BatteryState:
    """A single-cell measurement message: V, I (ROS sign), T and stamp; the rest unmeasured (NaN).

    ``full``: the cell is known full (rest after a completed charge): status FULL instead of
    the status the current implies.
    """
    msg = BatteryState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.voltage = float(voltage_v)
    msg.current = float(current_to_ros(current_a))
    msg.temperature = float(temperature_c)
    msg.charge = math.nan
    msg.capacity = math.nan
    msg.design_capacity = math.nan
    msg.percentage = math.nan
    msg.power_supply_status = (
        BatteryState.POWER_SUPPLY_STATUS_FULL if full else power_supply_status(current_a)
    )
    msg.power_supply_health = BatteryState.POWER_SUPPLY_HEALTH_UNKNOWN
    msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LION
    msg.present = True
    return msg


def pack_measurement_to_msg(
    stamp_ns: int,
    current_a: float,
    cell_voltage_v: np.ndarray,
    cell_temperature_c: np.ndarray,
    frame_id: str = "",
    full: bool = False,
) -> BatteryState:
    """A pack measurement: the string current, ``cell_voltage[]``/``cell_temperature[]`` per cell.

    ``voltage`` is the string voltage (sum of the cells), ``temperature`` the hottest cell.
    """
    cell_voltage_v = np.asarray(cell_voltage_v, dtype=np.float64)
    cell_temperature_c = np.asarray(cell_temperature_c, dtype=np.float64)
    msg = measurement_to_msg(
        stamp_ns,
        current_a,
        float(np.sum(cell_voltage_v)),
        float(np.max(cell_temperature_c)),
        frame_id,
        full,
    )
    msg.cell_voltage = float32_field(cell_voltage_v)
    msg.cell_temperature = float32_field(cell_temperature_c)
    return msg


def state_msg(
    stamp: Time,
    soc: float,
    current_a: float,
    voltage_v: float,
    temperature_c: float,
    capacity_ah: float,
    design_capacity_ah: float,
    health: int = BatteryState.POWER_SUPPLY_HEALTH_UNKNOWN,
    frame_id: str = "",
    msg: BatteryState | None = None,
) -> BatteryState:
    """An estimate as BatteryState: ``percentage`` = SOC in [0, 1], ``charge`` = SOC x capacity.

    ``msg``: a message to fill instead of a new one (a node's own, filled again for every sample:
    building a BatteryState costs more than setting its fields); the fields this does not set
    (cell arrays, location, serial number) keep what they hold.
    """
    msg = BatteryState() if msg is None else msg
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.voltage = float(voltage_v)
    msg.current = float(current_to_ros(current_a))
    msg.temperature = float(temperature_c)
    msg.percentage = float(soc)
    msg.capacity = float(capacity_ah)
    msg.design_capacity = float(design_capacity_ah)
    msg.charge = float(soc * capacity_ah)
    msg.power_supply_status = power_supply_status(current_a)
    msg.power_supply_health = health
    msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LION
    msg.present = True
    return msg


#: Columns of the EKF node's output array (``battery/ekf/output``), one row per cell.
#: Stamps are exact (integers in float64); current is in the core sign (positive on discharge);
#: ``accepted`` is 1 for a cell whose sample the filter used (0: rejected, the row repeats its state).
EKF_COLUMNS = (
    "stamp_sec",
    "stamp_nanosec",
    "record_index",
    "accepted",
    "soc",
    "soc_std",
    "filter_soc_std",
    "vrc_v",
    "voltage_pred_v",
    "innovation_v",
    "innovation_var_v2",
    "soh",
    "voltage_v",
    "current_a",
    "temperature_c",
    "dt_s",
    "capacity_ah",
    "design_capacity_ah",
    "soc_min",
    "soc_max",
)
EKF_ROW_LABEL = "cell"

#: Columns of ``battery/cell_soc`` (the residual node's per-cell companion of ``battery/state``),
#: one row per cell, same stamp as the ``battery/state`` message it accompanies.
CELL_SOC_COLUMNS = (
    "stamp_sec",
    "stamp_nanosec",
    "record_index",
    "accepted",
    "soc",
    "soc_ekf",
    "correction",
    "window_full",
    "soh",
    "capacity_ah",
    "soc_std",
)


def table_array(
    columns: dict[str, np.ndarray | float], names: tuple[str, ...], n_rows: int | None = None
) -> np.ndarray:
    """Per-cell columns (every name of ``names``) as one float64 table, a row per cell.

    Filled column by column: what ``np.column_stack`` of the float64 columns gives, without a
    converted copy of each column first (19 of them per EKF output). With ``n_rows``, a column
    may be one number, the same in every row.
    """
    n_rows = len(columns[names[0]]) if n_rows is None else n_rows
    table = np.empty((n_rows, len(names)))
    for i, name in enumerate(names):
        table[:, i] = columns[name]
    return table


def table_columns(table: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The columns of a table, by name: views, laid out exactly as :func:`table_from_msg` gives them."""
    return {name: table[:, i] for i, name in enumerate(names)}


def array_msg(
    table: np.ndarray, names: tuple[str, ...], msg: Float64MultiArray | None = None
) -> Float64MultiArray:
    """A table of :func:`table_array` as a labelled 2-D array.

    ``layout.dim[0]`` is the cell axis (label ``cell``), ``layout.dim[1]`` the column axis,
    whose label lists ``names`` comma-separated, so a reader can check the layout. ``msg``: a
    message to fill instead of a new one (a node's own, filled again for every sample, as
    :func:`state_msg` does); its layout is built again only when the table's shape is new.
    """
    n_rows, n_cols = table.shape
    label = ",".join(names)
    msg = Float64MultiArray() if msg is None else msg
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].size != n_rows or dims[1].size != n_cols or dims[1].label != label:
        msg.layout.dim = [
            MultiArrayDimension(label=EKF_ROW_LABEL, size=n_rows, stride=n_rows * n_cols),
            MultiArrayDimension(label=label, size=n_cols, stride=n_cols),
        ]
        msg.layout.data_offset = 0
    msg.data = float64_field(table)
    return msg


def table_msg(columns: dict[str, np.ndarray], names: tuple[str, ...]) -> Float64MultiArray:
    """Pack per-cell columns (every name of ``names``) into a labelled 2-D array (:func:`array_msg`)."""
    return array_msg(table_array(columns, names), names)


def table_from_msg(msg: Float64MultiArray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Unpack :func:`table_msg`; a layout with other columns raises ``ValueError``."""
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != EKF_ROW_LABEL or dims[1].label != ",".join(names):
        labels = [d.label for d in dims]
        raise ValueError(f"table layout not understood: dim labels {labels}")
    n_rows, n_cols = int(dims[0].size), int(dims[1].size)
    data = np.asarray(msg.data, dtype=np.float64)
    if len(data) != msg.layout.data_offset + n_rows * n_cols:
        raise ValueError(f"table holds {len(data)} values, layout says {n_rows} x {n_cols}")
    return table_columns(data[msg.layout.data_offset :].reshape(n_rows, n_cols), names)


def ekf_output_msg(columns: dict[str, np.ndarray]) -> Float64MultiArray:
    """The EKF node's output table (:data:`EKF_COLUMNS`), one row per cell."""
    return table_msg(columns, EKF_COLUMNS)


def ekf_output_from_msg(msg: Float64MultiArray) -> dict[str, np.ndarray]:
    """Unpack :func:`ekf_output_msg`; a layout that is not this one raises ``ValueError``."""
    try:
        return table_from_msg(msg, EKF_COLUMNS)
    except ValueError as exc:
        raise ValueError(f"EKF output: {exc}") from None


def stamp_from_columns(columns: dict[str, np.ndarray], row: int = 0) -> Time:
    """The measurement stamp carried in an EKF output row."""
    return Time(sec=int(columns["stamp_sec"][row]), nanosec=int(columns["stamp_nanosec"][row]))
