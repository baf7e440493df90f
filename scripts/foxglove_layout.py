"""Write the Foxglove layout for the pipeline's recorded bags: docs/foxglove/dosoc_ros.layout.json.

    .venv/bin/python scripts/foxglove_layout.py [-o docs/foxglove/dosoc_ros.layout.json]

Panels: the pack SOC of every estimator beside the reference, the innovation of one cell, that
cell's SOC columns, the measurement, and the /diagnostics summary and detail. The per-cell
tables (``battery/ekf/output``, ``battery/cell_soc``) are Float64MultiArray rows whose column
names are in the message's own ``layout.dim[1].label``; Foxglove indexes arrays by number only,
so two user scripts in the layout read those labels and republish each row as an object with a
field per column (``/studio_script/battery/cell_soc.cells[:]{cell==$cell}.soc``). The column
lists come from ``dosoc_ros.ros.messages``, so a column added there reaches the layout when this
script is run again; ``test/ros/test_foxglove_layout.py`` checks that the file is what this
script writes and that it names only topics and fields the nodes publish.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.bringup import THETA0_NAMESPACE
from dosoc_ros.ros.node_parameters import HARDWARE_ID

LAYOUT_FILE = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "dosoc_ros.layout.json"
#: Prefix Foxglove requires of a user script's output topic.
SCRIPT_PREFIX = "/studio_script"
#: The layout's global variable: the cell the per-cell plots show (the Variables sidebar sets it).
CELL_VARIABLE = "cell"
#: Diagnostics arrive once a second per node; a bag played slowly must not show them as stale.
SECONDS_UNTIL_STALE = 60

SCRIPT_TEMPLATE = """\
// dosoc_ros: {topic} by column name.
// The node publishes one std_msgs/Float64MultiArray row per cell: layout.dim[0] is "cell" and
// layout.dim[1].label lists the columns, comma-separated. Foxglove indexes arrays by number only,
// so this script reads the labels of every message and republishes each row as an object with
// one field per column, stamped with the measurement's stamp, for plots that say what they show:
//   {output}.cells[:]{{cell==${variable}}}.{example}
import {{ Input, Time }} from "./types";

export const inputs = ["{topic}"];
export const output = "{output}";

type Cell = {{
  cell: number;
{fields}
}};

type Output = {{
  header: {{ stamp: Time; frame_id: string }};
  columns: string[];
  cells: Cell[];
}};

export default function script(event: Input<"{topic}">): Output | undefined {{
  const {{ layout, data }} = event.message;
  if (layout.dim.length !== 2 || layout.dim[0]?.label !== "cell") {{
    return undefined;
  }}
  const columns = layout.dim[1]!.label.split(",");
  const width = layout.dim[1]!.size;
  const cells: Cell[] = [];
  for (let i = 0; i < layout.dim[0]!.size; i++) {{
    const row: Record<string, number> = {{ cell: i }};
    columns.forEach((name, j) => {{
      row[name] = data[layout.data_offset + i * width + j] ?? NaN;
    }});
    cells.push(row as Cell);
  }}
  const first = cells[0];
  const stamp: Time = first ? {{ sec: first.stamp_sec, nsec: first.stamp_nanosec }} : event.receiveTime;
  return {{ header: {{ stamp, frame_id: "" }}, columns, cells }};
}}
"""


def absolute(relative: str, namespace: str = "") -> str:
    return f"{namespace}/{relative}"


def script_output(topic: str) -> str:
    return SCRIPT_PREFIX + topic


def user_script(topic: str, columns: tuple[str, ...], example: str) -> dict:
    fields = "\n".join(f"  {name}: number;" for name in columns)
    source = SCRIPT_TEMPLATE.format(
        topic=topic, output=script_output(topic), fields=fields, example=example, variable=CELL_VARIABLE
    )
    return {"name": f"{topic.strip('/').replace('/', '_')}_by_column", "sourceCode": source}


def series(path: str, label: str) -> dict:
    return {"value": path, "enabled": True, "timestampMethod": "headerStamp", "label": label}


def plot(title: str, paths: list[dict]) -> dict:
    return {
        "title": title,
        "paths": paths,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    }


def cell_column(table_topic: str, column: str) -> str:
    """A column of the chosen cell's row, by name, from the labelling script's output."""
    return f"{script_output(table_topic)}.cells[:]{{cell==${CELL_VARIABLE}}}.{column}"


def layout() -> dict:
    ekf_output, cell_soc = absolute(topics.EKF_OUTPUT), absolute(topics.CELL_SOC)
    soc = plot(
        "Pack SOC of every estimator (fraction) and the reference",
        [
            series(f"{absolute(topics.SOC_TRUTH)}.percentage", "reference SOC (battery/soc_truth)"),
            series(f"{absolute(topics.EKF_STATE, THETA0_NAMESPACE)}.percentage", "EKF, theta0 (bringup)"),
            series(f"{absolute(topics.EKF_STATE)}.percentage", "DO-EKF (battery/ekf/state)"),
            series(f"{absolute(topics.STATE)}.percentage", "DO-EKFRes (battery/state)"),
        ],
    )
    innovation = plot(
        f"Innovation, V, of the cell in variable {CELL_VARIABLE} (battery/ekf/output)",
        [
            series(cell_column(ekf_output, "innovation_v"), "innovation_v"),
            series(cell_column(ekf_output, "vrc_v"), "vrc_v"),
        ],
    )
    cell = plot(
        f"SOC of the cell in variable {CELL_VARIABLE} (battery/cell_soc)",
        [
            series(cell_column(cell_soc, "soc"), "soc (DO-EKFRes)"),
            series(cell_column(cell_soc, "soc_ekf"), "soc_ekf (DO-EKF)"),
            series(cell_column(cell_soc, "soc_std"), "soc_std"),
            series(cell_column(cell_soc, "correction"), "correction (residual)"),
        ],
    )
    measurement = absolute(topics.MEASUREMENT)
    meas = plot(
        "Measurement (battery/measurement; current negative on discharge)",
        [
            series(f"{measurement}.voltage", "voltage, V"),
            series(f"{measurement}.current", "current, A"),
            series(f"{measurement}.temperature", "temperature, degC"),
        ],
    )
    diag_topic = topics.DIAGNOSTICS
    config = {
        "Plot!soc": soc,
        "Plot!innovation": innovation,
        "Plot!cellsoc": cell,
        "Plot!measurement": meas,
        "DiagnosticSummary!diagnostics": {
            "minLevel": 0,
            "pinnedIds": [],
            "topicToRender": diag_topic,
            "hardwareIdFilter": "",
            "sortByLevel": True,
            "secondsUntilStale": SECONDS_UNTIL_STALE,
        },
        "DiagnosticStatusPanel!diagnostics": {
            "topicToRender": diag_topic,
            "selectedHardwareId": HARDWARE_ID.default,
            "numericPrecision": 4,
            "secondsUntilStale": SECONDS_UNTIL_STALE,
        },
    }
    return {
        "configById": config,
        "globalVariables": {CELL_VARIABLE: 0},
        "userNodes": {
            "dosoc-ekf-output": user_script(ekf_output, messages.EKF_COLUMNS, "innovation_v"),
            "dosoc-cell-soc": user_script(cell_soc, messages.CELL_SOC_COLUMNS, "soc"),
        },
        "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "first": {
                "direction": "column",
                "first": "Plot!soc",
                "second": {
                    "direction": "column",
                    "first": "Plot!innovation",
                    "second": "Plot!cellsoc",
                    "splitPercentage": 50,
                },
                "splitPercentage": 40,
            },
            "second": {
                "direction": "column",
                "first": "DiagnosticSummary!diagnostics",
                "second": {
                    "direction": "column",
                    "first": "DiagnosticStatusPanel!diagnostics",
                    "second": "Plot!measurement",
                    "splitPercentage": 55,
                },
                "splitPercentage": 35,
            },
            "splitPercentage": 62,
        },
    }


def layout_text() -> str:
    return json.dumps(layout(), indent=2) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=LAYOUT_FILE)
    args = parser.parse_args()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(layout_text())
    print(f"foxglove layout -> {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
