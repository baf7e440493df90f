"""Every node's parameters, declared up front in one style: one :class:`ParamSpec` list per node.

A node passes its list to :func:`~dosoc_ros.ros.parameters.declare_parameters` at the top of
its constructor, which gives each parameter its descriptor (description, range or choices,
read-only unless it can change live) and rejects a bad value with its reason. README's node
parameter tables are generated from these lists (``test/ros/parameter_docs.py``), so what
``ros2 param describe`` shows and what README says are one text.
"""

from __future__ import annotations

from dosoc_ros import bag
from dosoc_ros.data import nasa
from dosoc_ros.data.screening import TEMPERATURE_RANGE_C
from dosoc_ros.data.simulation import CURRENT_SOURCES
from dosoc_ros.data.simulation_setup import SOURCES
from dosoc_ros.estimation.registry import DEFAULT_ESTIMATOR, DESCRIPTIONS, ESTIMATORS
from dosoc_ros.estimation.std_calibration import MISFIT_WARN_V
from dosoc_ros.ros import qos, topics
from dosoc_ros.ros.parameters import ParamSpec

#: One BatteryState per pack (``cell_voltage[]``), or one per cell on its own topic.
MEASUREMENT_MODES = ("pack", "cell_topics")
#: What the recorder records unless told otherwise: the measurement, truth, every estimate, diagnostics.
DEFAULT_RECORDED_TOPICS = (
    topics.MEASUREMENT,
    topics.SOC_TRUTH,
    topics.EKF_STATE,
    topics.EKF_OUTPUT,
    topics.STATE,
    topics.CELL_SOC,
    topics.DIAGNOSTICS,
)


def _required(value: object) -> str | None:
    return None if value else "is required: the bag directory to play"


#: The battery these nodes estimate, named in every /diagnostics status they publish.
HARDWARE_ID = ParamSpec(
    "hardware_id",
    "battery",
    "hardware_id of every /diagnostics status (the pack or BMS this pipeline is for)",
)
#: Loss detection from the input stamps (:mod:`dosoc_ros.data.stamp_gaps`).
EXPECTED_PERIOD = ParamSpec(
    "expected_period_s",
    0.0,
    "sample period of the input stamps for loss detection, s; 0: learned per record "
    "(median of its first 8 intervals)",
    low=0.0,
    high=3600.0,
)
LOSS_WARN_FRACTION = ParamSpec(
    "loss_warn_fraction",
    0.0,
    "WARN when a period's lost and late input samples exceed this share of the samples due (0: any)",
    read_only=False,
    low=0.0,
    high=1.0,
)
#: ``power_supply_technology`` of battery/state, by BatteryState's constant names.
TECHNOLOGIES = ("UNKNOWN", "NIMH", "LION", "LIPO", "LIFE", "NICD", "LIMN", "TERNARY", "VRLA")


CELL_SIM_NODE = [
    ParamSpec("source", "nasa", "nasa: replay NASA cycles; synthetic: step the ECM live", choices=SOURCES),
    ParamSpec(
        "at_end",
        "idle",
        "exit or idle once a finite playback (NASA cycles, a synthetic scenario) published its last sample",
        choices=("exit", "idle"),
    ),
    ParamSpec(
        "rate_factor", 1.0, "data seconds per node-clock second (100: 100x real time)", low=1e-3, high=1e6
    ),
    ParamSpec(
        "timer_rate_hz", 50.0, "timer frequency; each tick publishes the samples due", low=0.1, high=10000.0
    ),
    ParamSpec(
        "max_burst", 20, "most samples one tick publishes (the rest follow next tick)", low=1, high=1000
    ),
    ParamSpec(
        "record_gap_s",
        3600.0,
        "rest between records, added to the stamps (not waited for)",
        low=0.0,
        high=1e7,
    ),
    ParamSpec("frame_id", "battery", "header.frame_id of the published messages"),
    ParamSpec("nasa_cell", "B0005", "NASA cell to replay", choices=nasa.CELLS),
    ParamSpec("first_cycle", 1, "first NASA discharge cycle to replay (1-based)", low=1, high=10000),
    ParamSpec(
        "last_cycle", 0, "last NASA discharge cycle to replay (inclusive); 0: the last one", low=0, high=10000
    ),
    ParamSpec("cell_file", "params/synthetic/cell_reference.yaml", "synthetic: the true cell's profile YAML"),
    ParamSpec(
        "current_source",
        "drive_cycle",
        "synthetic: drive_cycle (the benchmark generator), csv (current_file, looped) "
        "or command (battery/current_command)",
        choices=CURRENT_SOURCES,
    ),
    ParamSpec("current_file", "", "synthetic, current_source csv: CSV with time_s, current_a (+ discharge)"),
    ParamSpec("sample_period_s", 1.0, "synthetic: simulated seconds between samples", low=1e-3, high=3600.0),
    ParamSpec("soc0", 0.9, "synthetic: SOC of a rested cell at the start of every record", low=0.0, high=1.0),
    ParamSpec("soh", 1.0, "synthetic: the cell's state of health", low=0.05, high=1.5),
    ParamSpec(
        "n_cells", 1, "synthetic: cells of a series pack (a NASA replay is one cell)", low=1, high=1024
    ),
    ParamSpec(
        "measurement_mode",
        "pack",
        "pack: one BatteryState per sample (cell_voltage[] for a pack); "
        "cell_topics: one per cell on battery/cell_<i>/measurement",
        choices=MEASUREMENT_MODES,
    ),
    ParamSpec("capacity_spread", 0.0, "synthetic pack: relative std of cell capacity", low=0.0, high=0.2),
    ParamSpec("resistance_spread", 0.0, "synthetic pack: relative std of cell R0 and R1", low=0.0, high=0.2),
    ParamSpec("soc0_spread", 0.0, "synthetic pack: std of the cells' initial SOC", low=0.0, high=0.2),
    ParamSpec("ambient_c", 25.0, "synthetic: ambient temperature, degC", low=-40.0, high=80.0),
    ParamSpec(
        "soc_floor",
        0.05,
        "synthetic: below this SOC the cell is recharged (command: cut off)",
        low=0.0,
        high=1.0,
    ),
    ParamSpec(
        "seed", 447, "synthetic: seed of the sensor noise, bias and drive cycles", low=0, high=2**31 - 1
    ),
    ParamSpec("voltage_noise_v", 0.002, "synthetic: voltage noise std, V", low=0.0, high=1.0),
    ParamSpec("current_noise_a", 0.010, "synthetic: current noise std, A", low=0.0, high=100.0),
    ParamSpec("temperature_noise_c", 0.2, "synthetic: temperature noise std, degC", low=0.0, high=100.0),
    ParamSpec("voltage_bias_max_v", 0.003, "synthetic: voltage bias drawn in +-this, V", low=0.0, high=1.0),
    ParamSpec("current_bias_max_a", 0.020, "synthetic: current bias drawn in +-this, A", low=0.0, high=100.0),
    ParamSpec(
        "temperature_bias_max_c",
        0.5,
        "synthetic: temperature bias drawn in +-this, degC",
        low=0.0,
        high=100.0,
    ),
    ParamSpec(
        "wait_for_subscribers",
        0,
        "start only once battery/measurement has this many subscribers",
        low=0,
        high=1000,
    ),
    ParamSpec(
        "wait_for_topics",
        (),
        "start only once each of these topics also has a subscriber, and 0.5 s later (relative names "
        "resolve in the namespace), e.g. battery/state: a recorder subscribes to it once residual_node is up",
    ),
    ParamSpec(
        "wait_timeout_s",
        0.0,
        "longest wait for those subscribers, then start anyway with a warning, s; 0: no limit",
        low=0.0,
        high=86400.0,
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.01, high=3600.0),
    HARDWARE_ID,
]


EKF_NODE = [
    ParamSpec(
        "cell_file",
        "params/nasa/cell.yaml",
        "cell profile YAML (relative paths also resolve in the package share)",
    ),
    ParamSpec(
        "qr_file", "params/nasa/qr.yaml", "optimised Q/R YAML of dosoc train qr; empty: the paper's theta0"
    ),
    ParamSpec(
        "estimator",
        DEFAULT_ESTIMATOR,
        "estimator by name: " + "; ".join(f"{name}: {text}" for name, text in DESCRIPTIONS.items()),
        choices=tuple(ESTIMATORS),
    ),
    ParamSpec(
        "n_cells",
        1,
        "cells of the pack (1: voltage/temperature; more: cell_voltage[]); with pack_file: its count",
        low=1,
        high=1024,
    ),
    ParamSpec(
        "pack_file",
        "",
        "YAML with per-cell profile, SOH and initial SOC (dosoc_ros.cell.pack); empty: identical cells",
    ),
    ParamSpec(
        "measurement_mode",
        "pack",
        "pack: one BatteryState per pack on battery/measurement; "
        "cell_topics: one per cell on battery/cell_<i>/measurement",
        choices=MEASUREMENT_MODES,
    ),
    ParamSpec(
        "cell_sync_queue",
        10,
        "cell_topics: stamps waiting for missing cells; beyond this the oldest is filtered without them",
        low=1,
        high=10000,
    ),
    ParamSpec(
        "reinit_gap_s",
        600.0,
        "a stamp gap longer than this starts a new record (cell rested: filter from OCV)",
        low=1e-3,
        high=1e7,
    ),
    ParamSpec(
        "soh",
        0.0,
        "fixed SOH for every record; 0: causal SOH (previous record's discharged Ah / capacity)",
        low=0.0,
        high=2.0,
    ),
    ParamSpec(
        "assumed_temperature_c",
        25.0,
        "temperature of a cell whose measurements leave it unmeasured (NaN, as BatteryState allows) "
        "before any was measured (after one: the last measured), degC; counted in /diagnostics "
        "(temperature_assumed)",
        low=-60.0,
        high=100.0,
    ),
    ParamSpec(
        "voltage_margin_v",
        1.6,
        "samples outside the OCV table's voltage range by more than this, or below 40 % of its lowest "
        "voltage (a dropout), are dropped, V",
        low=0.0,
        high=100.0,
    ),
    ParamSpec(
        "current_max_abs_a",
        0.0,
        "samples with |current| above this are dropped, A (0: 10 C of the cell profile's capacity)",
        low=0.0,
        high=1e5,
    ),
    ParamSpec(
        "temperature_min_c",
        TEMPERATURE_RANGE_C[0],
        "samples with a temperature below this are dropped, degC (a sensor fault: 0 K, a unit error), "
        "as dosoc estimate's --temperature-range-c",
        low=-273.15,
        high=1000.0,
    ),
    ParamSpec(
        "temperature_max_c",
        TEMPERATURE_RANGE_C[1],
        "samples with a temperature above this are dropped, degC (kelvin sent as degC), as dosoc "
        "estimate's --temperature-range-c",
        low=-273.15,
        high=1000.0,
    ),
    ParamSpec(
        "measurement_qos",
        "reliable",
        "subscription QoS of battery/measurement",
        choices=qos.MEASUREMENT_QOS_CHOICES,
    ),
    ParamSpec("state_file", "", "save the filter state here on shutdown and restore it at start; empty: off"),
    ParamSpec(
        "state_save_period_s",
        1.0,
        "also save the state this often, s (bounds what a kill -9 loses); 0: only on shutdown",
        low=0.0,
        high=86400.0,
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.01, high=3600.0),
    ParamSpec(
        "nis_warn",
        25.0,
        "WARN when the period's mean normalised innovation squared exceeds this",
        read_only=False,
        low=0.0,
        high=1e12,
    ),
    ParamSpec(
        "misfit_warn_v",
        MISFIT_WARN_V,
        "WARN when a cell's innovation RMS over the last innovation window exceeds this, V: the cell "
        "profile does not fit the cell (0: off)",
        read_only=False,
        low=0.0,
        high=10.0,
    ),
    ParamSpec(
        "online_capacity",
        False,
        "follow each cell's capacity from partial swings between rests; the SOH then comes from it, and "
        "the OCV curve's error learned at the rests is taken out of the filter",
    ),
    ParamSpec("frame_id", "", "header.frame_id of the published messages (the measurement's when empty)"),
    HARDWARE_ID,
    EXPECTED_PERIOD,
    LOSS_WARN_FRACTION,
]


RESIDUAL_NODE = [
    ParamSpec(
        "model_file",
        "params/nasa/residual.pt",
        "TorchScript residual model (dosoc train residual); empty: publish the DO-EKF SOC",
    ),
    ParamSpec(
        "end_of_life_soh", 0.7, "power_supply_health DEAD below this SOH (capacity fade)", low=0.0, high=1.0
    ),
    ParamSpec(
        "overheat_c", 60.0, "power_supply_health OVERHEAT above this temperature, degC", low=-50.0, high=200.0
    ),
    ParamSpec(
        "cold_c", -20.0, "power_supply_health COLD below this temperature, degC", low=-100.0, high=100.0
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.01, high=3600.0),
    ParamSpec("frame_id", "", "header.frame_id of battery/state (empty: none)"),
    ParamSpec(
        "fallback_error_count",
        10,
        "ERROR once this many corrections were non-finite or beyond the model's clip (those samples "
        "carry the DO-EKF SOC; fewer: WARN)",
        low=1,
        high=2**31 - 1,
    ),
    ParamSpec("location", "", "BatteryState.location of battery/state (where the pack is installed)"),
    ParamSpec("serial_number", "", "BatteryState.serial_number of battery/state"),
    ParamSpec(
        "power_supply_technology",
        "LION",
        "BatteryState.power_supply_technology of battery/state",
        choices=TECHNOLOGIES,
    ),
    HARDWARE_ID,
    EXPECTED_PERIOD,
    LOSS_WARN_FRACTION,
]


RECORDER_NODE = [
    ParamSpec(
        "topics", DEFAULT_RECORDED_TOPICS, "topics to record (relative names resolve in the namespace)"
    ),
    ParamSpec("output", "", "bag directory to create, refused if it exists (empty: rosbag2_<date>-<time>)"),
    ParamSpec(
        "flush_interval_s",
        bag.FLUSH_INTERVAL_S,
        "longest time data waits in memory; bounds what a SIGKILL loses, s",
        low=0.01,
        high=10.0,
    ),
    ParamSpec(
        "chunk_size_bytes", bag.CHUNK_SIZE_BYTES, "MCAP chunk size before compression", low=1024, high=2**26
    ),
    ParamSpec(
        "discovery_period_s",
        0.1,
        "how often to look for publishers of topics not yet subscribed, s",
        low=0.01,
        high=10.0,
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.05, high=60.0),
    EXPECTED_PERIOD,
    ParamSpec(
        "reinit_gap_s",
        600.0,
        "loss detection: a stamp gap longer than this is a break between records, not loss",
        low=1e-3,
        high=1e7,
    ),
    LOSS_WARN_FRACTION,
]


BAG_PLAYER_NODE = [
    ParamSpec(
        "bag",
        "",
        "bag directory (required; relative paths also resolve in the package share)",
        check=_required,
    ),
    ParamSpec("topics", (), "topics to play (empty: all)"),
    ParamSpec(
        "pace",
        "timed",
        "timed: recorded spacing / rate; keep_up: as fast as consumers keep up",
        choices=("timed", "keep_up"),
    ),
    ParamSpec(
        "rate",
        1.0,
        "timed: speed factor (10: ten times faster than recorded)",
        read_only=False,
        low=0.01,
        high=10000.0,
    ),
    ParamSpec(
        "max_gap_s",
        0.0,
        "timed: log-time gaps longer than this are shortened to it (NASA cycles rest for hours); 0: keep",
        low=0.0,
        high=1e9,
    ),
    ParamSpec(
        "max_in_flight",
        20,
        "keep_up: messages ahead of the answers, or per acknowledged batch",
        low=1,
        high=10000,
    ),
    ParamSpec("pace_topic", "", "keep_up: topic whose messages answer pace_source_topic (empty: DDS acks)"),
    ParamSpec("pace_msgtype", "sensor_msgs/msg/BatteryState", "keep_up: message type of pace_topic"),
    ParamSpec(
        "pace_source_topic", "/battery/measurement", "the played topic answered (keep_up) and waited for"
    ),
    ParamSpec(
        "pace_timeout_s", 1.0, "keep_up: go on after this long without an answer, s", low=0.01, high=600.0
    ),
    ParamSpec(
        "wait_for_subscribers",
        0,
        "matched subscriptions pace_source_topic needs (other topics: 1) before playing",
        low=0,
        high=100,
    ),
    ParamSpec(
        "wait_timeout_s", 10.0, "longest wait for subscribers, then play anyway, s", low=0.0, high=3600.0
    ),
    ParamSpec(
        "at_end",
        "exit",
        "exit or idle once the bag is played",
        read_only=False,
        choices=("exit", "idle"),
    ),
    ParamSpec("tick_s", 0.002, "playback timer period, s", low=0.0001, high=1.0),
    ParamSpec(
        "diagnostics_period_s", 1.0, "period of the /diagnostics progress status, s", low=0.05, high=60.0
    ),
]


#: Node executable name -> its parameters, in README's order.
BY_NODE = {
    "cell_sim_node": CELL_SIM_NODE,
    "ekf_node": EKF_NODE,
    "residual_node": RESIDUAL_NODE,
    "recorder_node": RECORDER_NODE,
    "bag_player_node": BAG_PLAYER_NODE,
}
