"""Helpers for the node tests: spinning, collecting messages, offline reference, params files."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from dosoc_ros.data.csv_table import MeasurementTable, split_records
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.ros import messages, params_file, qos, topics

REPO = Path(__file__).resolve().parents[2]


def spin_until(executor, condition, timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout_s`` passes; the final value."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return bool(condition())


def overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Collector:
    """Subscribes to topics with the stream QoS and keeps every message, in arrival order."""

    def __init__(self, node: Node, topic_types: dict[str, type], qos_profile=None):
        self.node = node
        self.messages: dict[str, list] = {t: [] for t in topic_types}
        self.subscriptions = [
            node.create_subscription(
                msg_type,
                topic,
                lambda m, t=topic: self.messages[t].append(m),
                qos_profile or qos.stream_qos(),
            )
            for topic, msg_type in topic_types.items()
        ]

    def count(self, topic: str) -> int:
        return len(self.messages[topic])


def collect_diagnostics(
    probe: Node, nodes: list[Node], into: list[DiagnosticStatus], depth: int = 50
) -> None:
    """Append to ``into`` the /diagnostics statuses of ``nodes`` only, in arrival order.

    A status from a node outside the test that shares its domain (one started by hand with a fixed
    ``ROS_DOMAIN_ID``, which takes no domain lock) must not be read as the test's own.
    """
    names = tuple(n.get_fully_qualified_name() + ":" for n in nodes)

    def keep(msg: DiagnosticArray) -> None:
        into.extend(s for s in msg.status if s.name.startswith(names))

    probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, keep, depth)


def table_from_measurements(msgs: list, record_index: np.ndarray, cell: int = 0) -> MeasurementTable:
    """The CSV table ``dosoc estimate`` would read for one cell of these measurements.

    Times count from the first stamp. The ``soc0`` column follows the EKF node's rule: a
    record whose first sample reports POWER_SUPPLY_STATUS_FULL starts known full (1.0).
    """
    stamps = np.array([messages.stamp_to_ns(m.header.stamp) for m in msgs], dtype=np.int64)
    meas = [messages.measurement_from_msg(m) for m in msgs]
    record_index = np.asarray(record_index, dtype=np.float64)
    starts = np.r_[True, np.diff(record_index) != 0]
    full = np.array([m.full[cell] for m in meas])
    columns = {
        "time_s": (stamps - stamps[0]) * 1e-9,
        "current_a": np.array([m.current_a[cell] for m in meas]),
        "voltage_v": np.array([m.voltage_v[cell] for m in meas]),
        "temperature_c": np.array([m.temperature_c[cell] for m in meas]),
        "cycle": record_index,
        "soc0": np.where(starts & full, 1.0, np.nan),
    }
    return MeasurementTable("stream", columns)


def offline_soc(pipeline: Pipeline, table: MeasurementTable, limits: ScreenLimits | None = None):
    """DO-EKF(Res) SOC of every accepted sample by the offline pipeline, records concatenated,
    and the SOH each record was filtered with (the profile's forecast)."""
    recs = split_records(table, pipeline.profile.capacity_ah, limits)
    batch = SequenceBatch.from_records(recs.records)
    out = pipeline.run(batch)
    return (
        np.concatenate(batch.unpad(out.ekf.soc)),
        np.concatenate(batch.unpad(out.soc)),
        batch.forecast(pipeline.profile).soh,
    )


def node_parameters(path: str | Path, node_name: str, namespace: str = "") -> dict:
    """The ``ros__parameters`` a params file gives ``namespace``/``node_name``, as rcl matches them
    (:mod:`dosoc_ros.ros.params_file`)."""
    return params_file.node_parameters(path, node_name, namespace)
