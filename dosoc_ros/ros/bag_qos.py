"""QoS profiles and message types between rclpy and rosbag2 metadata, for recording and replay.

A bag stores each topic's type name (``pkg/msg/Name``) and the QoS profiles its publishers
offered. The recorder converts live profiles into that form (:func:`offered_qos`) and
subscribes with a profile every publisher matches (:func:`adapted_qos`); the player
publishes with the recorded reliability and durability (:func:`replay_qos`).
"""

from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name`` (the packages are installed with rclpy)."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _qos_time(duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(ns // 10**9, ns % 10**9)


def offered_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile in the form rosbag2 metadata stores."""
    return Qos(
        QosHistory(int(profile.history)),
        profile.depth,
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _qos_time(profile.liveliness_lease_duration),
        profile.avoid_ros_namespace_conventions,
    )


def adapted_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """A subscription that matches every offered profile and keeps what they all can give.

    Reliable only if every publisher is reliable, transient-local only if every one is.
    """
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def replay_qos(offered: tuple[Qos, ...], depth: int, reliable: bool) -> QoSProfile:
    """The recorded publishers' reliability and durability; always reliable when ``reliable``."""
    recorded_reliable = all(q.reliability.name == "RELIABLE" for q in offered) if offered else True
    latched = bool(offered) and all(q.durability.name == "TRANSIENT_LOCAL" for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE
        if reliable or recorded_reliable
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
