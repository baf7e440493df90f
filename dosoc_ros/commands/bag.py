"""``dosoc bag``: make rosbag2 MCAP bags of NASA cycles or Panasonic drive cycles, inspect bags,
salvage killed or damaged ones.

``from-nasa`` writes one ``battery/measurement`` message (``sensor_msgs/BatteryState``, ROS
sign: current negative on discharge; unmeasured fields NaN) and one ``battery/soc_truth``
message (BatteryState with ``percentage`` = reference SOC, ``capacity`` = the cycle's
measured capacity) per sample. Stamps and log times are the cycle's start time from the
NASA index (taken as UTC) plus ``time_s``, so the cycles keep their real spacing in time.
Every cycle follows a completed CC-CV charge (``soc0`` = 1), so its rest samples before the
discharge current starts report ``power_supply_status`` FULL, which is what makes the EKF
node start the cycle known full.

``from-panasonic`` writes the same two topics for Panasonic 18650PF files (``soc_truth``'s
``capacity`` is the nominal 2.9 Ah the set's reference counts against). The files carry no clock
time, so stamps start at ``--origin`` (default the data set's publication date). A full start
follows a completed charge but the drive begins at once, so its first sample reports FULL; a
mid-run start (``--start mid``) reports none and the node guesses its SOC from the voltage.
Both need rclpy (the messages are built and serialized by the same code the nodes use).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

from dosoc_ros import bag
from dosoc_ros.commands.data import parse_range
from dosoc_ros.data import nasa, panasonic
from dosoc_ros.data.charge_status import full_start_mask
from dosoc_ros.data.records import Record
from dosoc_ros.files import FileFormatError
from dosoc_ros.provenance import provenance

#: Stamp origin of a Panasonic bag: the data set's publication date (its files carry no clock time).
PANASONIC_ORIGIN = "2018-06-21T00:00:00+00:00"
#: Rest between two files of one Panasonic bag, s (each file is a record of its own).
PANASONIC_GAP_S = 3600.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bag", help="make, inspect and recover rosbag2 MCAP bags", description=__doc__)
    which = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    n = which.add_parser("from-nasa", help="a bag of NASA discharge cycles (measurement + reference SOC)")
    n.add_argument("--cell", required=True, choices=nasa.CELLS)
    n.add_argument("--cycles", default="1-5", help="range such as 1-20, or all (default 1-5)")
    n.add_argument("-o", "--output", required=True, help="bag directory to create")
    n.add_argument("--overwrite", action="store_true", help="replace an existing bag directory")
    n.set_defaults(func=run_from_nasa)
    pan = which.add_parser("from-panasonic", help="a bag of Panasonic 18650PF drive cycles")
    pan.add_argument("--files", nargs="+", required=True, metavar="NAME", help="e.g. pan18650pf_25C_US06")
    pan.add_argument("--start", choices=panasonic.STARTS, default=panasonic.START_FULL, help="(default full)")
    pan.add_argument(
        "--origin",
        default=PANASONIC_ORIGIN,
        help=f"UTC time of the first file's first sample, ISO 8601 (default {PANASONIC_ORIGIN})",
    )
    pan.add_argument("-o", "--output", required=True, help="bag directory to create")
    pan.add_argument("--overwrite", action="store_true", help="replace an existing bag directory")
    pan.set_defaults(func=run_from_panasonic)
    r = which.add_parser(
        "recover",
        help="salvage a killed or damaged bag into a new bag; the original is never modified",
        description="Keeps every intact chunk of the bag's .mcap, skips damaged ones and reads on after "
        "them, and writes the result as a new bag (temporary directory + rename). Reports the chunks "
        "skipped, the messages kept and lost per topic and the byte ranges it could not use. Exit "
        "status 2 if the file holds no MCAP or no message survived.",
    )
    r.add_argument("bag", help="bag directory")
    r.add_argument(
        "-o",
        "--output",
        help="bag directory to write (default: <bag>_recovered beside the bag); must not exist",
    )
    r.set_defaults(func=run_recover)
    i = which.add_parser(
        "info",
        help="topics, types, QoS, counts and time span of a bag, and a check of its whole .mcap",
        description="Prints what the bag's metadata says, then reads the whole .mcap once to check it: "
        "each record's framing, each chunk's size and CRC, the message indexes, summary and footer, and "
        "the message counts. Exit status 2, naming where (byte offset, messages before it) and what, "
        "if the bag is cut short or damaged.",
    )
    i.add_argument("bag", help="bag directory")
    i.add_argument(
        "--no-check", action="store_true", help="print the metadata only (the check reads the whole .mcap)"
    )
    i.set_defaults(func=run_info)


def _ros():
    try:
        from rclpy.serialization import serialize_message

        from dosoc_ros.ros import messages, qos, topics
        from dosoc_ros.ros.recorder_node import offered_qos
    except ImportError as exc:
        raise FileFormatError(
            f"dosoc bag from-nasa and from-panasonic need rclpy (pip install -r requirements-ros.txt): {exc}"
        ) from exc
    return serialize_message, messages, qos, topics, offered_qos


def run_from_nasa(args: argparse.Namespace) -> int:
    records = nasa.load_cell(args.cell)
    wanted = parse_range(args.cycles, len(records))
    starts = nasa.cycle_start_ns(args.cell)
    cycles = [
        (records[c - 1], starts[c], args.cell, float(records[c - 1].meta["capacity_ah"])) for c in wanted
    ]
    source = f"NASA PCoE battery data set, cell {args.cell}, discharge cycles {args.cycles}"
    path, n = _write_bag(args, source, cycles)
    print(f"dosoc bag: {len(wanted)} cycle(s) of {args.cell}, {n} samples -> {path}")
    return 0


def run_from_panasonic(args: argparse.Namespace) -> int:
    try:
        origin = _dt.datetime.fromisoformat(args.origin)
        records = [panasonic.load_file(name, args.start) for name in args.files]
    except ValueError as exc:
        raise FileFormatError(f"dosoc bag from-panasonic: {exc}") from None
    if origin.tzinfo is None:
        raise FileFormatError(f"dosoc bag from-panasonic: --origin {args.origin!r} needs a UTC offset")
    start_ns = int(origin.timestamp()) * 10**9
    files = []
    for rec in records:
        files.append((rec, start_ns, rec.name, panasonic.NOMINAL_CAPACITY_AH))
        start_ns += int((float(rec.time_s[-1] - rec.time_s[0]) + PANASONIC_GAP_S) * 1e9)
    source = f"Panasonic 18650PF (Kollmeyer, Mendeley Data), {', '.join(args.files)}, {args.start} start"
    path, n = _write_bag(args, source, files)
    print(f"dosoc bag: {len(records)} Panasonic file(s), {args.start} start, {n} samples -> {path}")
    return 0


def _write_bag(
    args: argparse.Namespace, source: str, records: list[tuple[Record, int, str, float]]
) -> tuple[Path, int]:
    """A bag of ``battery/measurement`` and ``battery/soc_truth`` from ``(record, stamp of its first
    sample in ns, frame_id, reference capacity in Ah)``, each stamped from its own first sample on;
    returns its path and the measurements written."""
    serialize_message, messages, qos, topics, offered_qos = _ros()
    stream = [offered_qos(qos.stream_qos())]
    measurement, truth = f"/{topics.MEASUREMENT}", f"/{topics.SOC_TRUTH}"
    try:
        writer = bag.BagWriter(args.output, overwrite=args.overwrite)
    except FileExistsError as exc:
        raise FileFormatError(f"{exc} (or pass --overwrite)") from None
    writer.custom_data = {
        "dosoc_ros.source": source,
        **{f"dosoc_ros.{key}": str(value) for key, value in provenance().items()},
    }
    writer.add_topic(bag.BagTopic.of_type(measurement, "sensor_msgs/msg/BatteryState", stream))
    writer.add_topic(bag.BagTopic.of_type(truth, "sensor_msgs/msg/BatteryState", stream))
    for rec, first_ns, frame_id, capacity_ah in records:
        stamps = first_ns + ((rec.time_s - rec.time_s[0]) * 1e9).round().astype("int64")
        full = full_start_mask(rec.current_a, rec.soc0)
        for k, stamp in enumerate(stamps.tolist()):
            meas = messages.measurement_to_msg(
                stamp,
                rec.current_a[k],
                rec.voltage_v[k],
                rec.temperature_c[k],
                frame_id=frame_id,
                full=bool(full[k]),
            )
            writer.write(measurement, stamp, serialize_message(meas))
            meas.percentage = float(rec.soc_true[k])
            meas.capacity = capacity_ah
            meas.charge = float(rec.soc_true[k] * capacity_ah)
            writer.write(truth, stamp, serialize_message(meas))
    writer.close()
    return writer.path, writer.stats.counts[measurement]


def _per_topic(counts: dict[str, int]) -> str:
    return ", ".join(f"{topic} {n}" for topic, n in sorted(counts.items())) or "none"


def run_recover(args: argparse.Namespace) -> int:
    report = bag.recover_bag(args.bag, args.output)
    if report.output is None:
        print(f"dosoc bag: {report.path} is complete and intact ({report.messages} messages); nothing to do")
        return 0
    print(
        f"dosoc bag: recovered {report.messages} messages from {report.chunks} intact chunk(s) of "
        f"{report.source} into {report.output} (the original is unchanged)"
    )
    print(f"  kept: {_per_topic(report.counts)}")
    if report.damaged or report.lost:
        bound = "" if report.lost_exact else "at least "
        print(
            f"  lost: {bound}{report.lost_messages} messages ({_per_topic(report.lost)}); "
            f"{report.chunks_skipped} damaged chunk(s) skipped, {report.dropped_bytes} bytes unusable"
        )
    for span in report.damaged:
        print(f"  bytes {span.start}-{span.end - 1} ({span.size} bytes): {span.reason}")
    for note in report.notes:
        print(f"  note: {note}")
    if not (report.damaged or report.lost or report.notes):
        print("  lost: nothing (the .mcap is intact; the bag lacked its metadata.yaml)")
    return 0


def _qos_text(topic: bag.BagTopic) -> str:
    if not topic.offered_qos:
        return "qos unknown"
    return "; ".join(
        f"{q.reliability.name.lower()}, {q.durability.name.lower()}, "
        f"{q.history.name.lower()}{f' {q.depth}' if q.depth else ''}"
        for q in topic.offered_qos
    )


def run_info(args: argparse.Namespace) -> int:
    """Print the bag's metadata, then check its whole .mcap (:func:`~dosoc_ros.bag.check_bag`):
    a bag whose chunks fail their checks is said damaged (exit status 2), never complete."""
    info = bag.bag_info(args.bag)
    start = _dt.datetime.fromtimestamp(info.start_ns / 1e9, _dt.UTC).isoformat()
    print(f"bag:      {info.path}")
    print(f"start:    {start} ({info.start_ns} ns)")
    print(f"duration: {info.duration_ns / 1e9:.3f} s")
    print(f"messages: {info.message_count}")
    for topic in info.topics:
        print(f"  {topic.name}  {topic.msgtype}  {info.counts[topic.name]} msgs  [{_qos_text(topic)}]")
    files = len(list(Path(args.bag).glob("*.mcap")))
    if args.no_check or files != 1:
        reason = "--no-check" if args.no_check else f"{files} .mcap files: the check reads a bag of one"
        print(f"check:    skipped ({reason})")
        return 0
    check = bag.check_bag(args.bag)
    if check.intact:
        print(
            f"check:    complete and intact ({check.chunks} chunk(s), {check.messages} messages read; "
            "CRCs, indexes and counts agree)"
        )
        return 0
    print(f"check:    DAMAGED ({len(check.faults)} fault(s) in {check.source}, on stderr)")
    _print_faults(args.bag, check)
    return 2


def _print_faults(path: str, check: bag.BagCheck) -> None:
    print(f"dosoc bag: error: {check.source} is damaged:", file=sys.stderr)
    for fault in check.faults:
        print(
            f"  byte {fault.offset} (after {fault.messages_before} messages): {fault.reason}", file=sys.stderr
        )
    if check.recoverable:
        hint = (
            f"`dosoc bag recover {path}` salvages it into a new bag: every chunk that passes its checks "
            "is kept, damaged ones are skipped (the original is never modified)"
        )
    else:
        hint = (
            "`dosoc bag recover` does not mend this: it skips a record of unknown type as MCAP says, "
            "and leaves a bag whose chunks read intact as it is"
        )
    print(f"  {hint}", file=sys.stderr)
