"""README's node parameter tables, made from the nodes' own ``ParamSpec`` lists
(:mod:`dosoc_ros.ros.node_parameters`).

Each table sits under the README heading ``#### <node>`` and lists, per parameter, its name,
default, range or choices and description, as ``ros2 param describe`` would show them.
``python test/ros/parameter_docs.py`` rewrites the tables in place;
``test_parameter_docs.py`` fails while one is out of date.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from dosoc_ros.ros.node_parameters import BY_NODE
from dosoc_ros.ros.parameters import ParamSpec

README = Path(__file__).resolve().parents[2] / "README.md"
NODES: dict[str, list[ParamSpec]] = BY_NODE
HEADER = "| name | default | range | meaning |\n| --- | --- | --- | --- |"


def default_text(spec: ParamSpec) -> str:
    """The default as a params file would write it."""
    value = spec.default
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, tuple):
        return f"`[{', '.join(value)}]`"
    if isinstance(value, str):
        return f"`{value}`" if value else '`""`'
    return f"`{value!r}`"


def range_text(spec: ParamSpec) -> str:
    if spec.choices:
        return ", ".join(f"`{c}`" for c in spec.choices)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, int):
            return f"{int(spec.low)} .. {int(spec.high)}"
        return f"{spec.low:g} .. {spec.high:g}"
    return ""


def row(spec: ParamSpec) -> str:
    meaning = spec.description.replace("|", "\\|").replace("<", "\\<")  # no table break, no HTML tag
    if not spec.read_only:
        meaning += " (settable live)"
    return f"| `{spec.name}` | {default_text(spec)} | {range_text(spec)} | {meaning} |"


def table(specs: list[ParamSpec]) -> str:
    return "\n".join([HEADER, *(row(s) for s in specs)])


def table_span(text: str, node: str) -> tuple[int, int]:
    """Where the first table under ``#### <node>`` starts and ends in ``text``."""
    heading = re.search(rf"^#### {re.escape(node)}\n", text, re.MULTILINE)
    if heading is None:
        raise ValueError(f"README has no heading '#### {node}'")
    section_end = re.search(r"^#{1,4} ", text[heading.end() :], re.MULTILINE)
    section = text[heading.end() : heading.end() + section_end.start() if section_end else len(text)]
    block = re.search(r"^\|.*\n(?:\|.*\n)*", section, re.MULTILINE)
    if block is None:
        raise ValueError(f"README's section '#### {node}' has no table")
    return heading.end() + block.start(), heading.end() + block.end()


def readme_table(text: str, node: str) -> str:
    start, end = table_span(text, node)
    return text[start:end].rstrip("\n")


def with_tables(text: str) -> str:
    """``text`` with every node's table replaced by the one its ParamSpec list gives."""
    for node, specs in NODES.items():
        start, end = table_span(text, node)
        text = text[:start] + table(specs) + "\n" + text[end:]
    return text


if __name__ == "__main__":
    old = README.read_text()
    new = with_tables(old)
    if new != old:
        README.write_text(new)
    print(f"{README}: {'tables rewritten' if new != old else 'tables already current'}", file=sys.stderr)
