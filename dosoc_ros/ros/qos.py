"""QoS profile of every topic, chosen per topic on purpose.

Measurements, EKF outputs and estimates are streams in which every sample matters: the
estimators integrate current over time, so a lost sample is a lost piece of charge, and the
pipeline test requires that no sample is lost at the default rate. They are therefore
RELIABLE. A reliable publisher also serves best-effort subscribers (plotters, ``ros2 topic
echo`` with sensor QoS), whereas a reliable subscriber would never match a best-effort
publisher; so the estimators subscribe reliably by default and the EKF node offers
``measurement_qos: sensor_data`` for a best-effort hardware driver. Depth: KEEP_LAST with
room for several seconds of bursts (the simulator publishes at most ``max_burst`` samples
per timer tick); VOLATILE durability, because a late joiner must not receive stale samples
as if they were new. ``/diagnostics`` follows diagnostic_updater (reliable, depth 10). The
current command keeps only the latest value a controller sent.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: Samples a stream topic buffers per reader and writer.
STREAM_DEPTH = 200


def stream_qos(depth: int = STREAM_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: measurement, EKF output, state and truth topics."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def measurement_subscription_qos(kind: str) -> QoSProfile:
    """QoS the EKF node subscribes with: ``reliable`` (default) or ``sensor_data`` (best effort)."""
    if kind == "reliable":
        return stream_qos()
    if kind == "sensor_data":
        return qos_profile_sensor_data
    raise ValueError(f"measurement_qos must be 'reliable' or 'sensor_data', got {kind!r}")


def diagnostics_qos() -> QoSProfile:
    """``/diagnostics``: reliable, depth 10, as diagnostic_updater publishes it."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def command_qos() -> QoSProfile:
    """Current command: reliable, only the latest value matters."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


MEASUREMENT_QOS_CHOICES = ("reliable", "sensor_data")
