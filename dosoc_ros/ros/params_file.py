"""Which ``ros__parameters`` a ROS params file gives a node, matched as rcl matches them.

A params file keys its sections by node name: ``node`` and ``/node`` (root namespace only),
``/ns/node``, nested namespace keys (``ns: {node: {ros__parameters: ...}}``), and the
wildcards ``*`` (exactly one name token) and ``**`` (any number of tokens, also none), so
``/**/node`` reaches ``node`` in every namespace and ``/**`` reaches every node. rcl refuses
a wildcard inside a token (``ekf_*``) and so does this reader. Every section that matches the
node's fully qualified name applies, in file order: a later one overrides an earlier one.
This module is ROS-free so tools and tests can read params files without a context.
"""

from __future__ import annotations

import re
from pathlib import Path

from dosoc_ros.files import FileFormatError, load_yaml_mapping

PARAMETERS_KEY = "ros__parameters"
_TOKEN = re.compile(r"[A-Za-z0-9_]+|\*|\*\*")


def _tokens(name: str) -> list[str]:
    return [t for t in name.split("/") if t]


def _check_pattern(pattern: str, where: str) -> None:
    bad = [t for t in _tokens(pattern) if not _TOKEN.fullmatch(t)]
    if bad or not _tokens(pattern):
        raise FileFormatError(
            f"{where}: section {pattern!r}: a name token must be alphanumerics or '_', '*' or '**'"
        )


def sections(data: dict, where: str = "params file") -> list[tuple[str, dict]]:
    """``(node pattern, ros__parameters)`` of every section, in file order, nested keys joined."""
    found: list[tuple[str, dict]] = []

    def walk(mapping: dict, prefix: str) -> None:
        for key, value in mapping.items():
            if key == PARAMETERS_KEY:
                if not isinstance(value, dict):
                    raise FileFormatError(f"{where}: section {prefix!r} has no ros__parameters mapping")
                _check_pattern(prefix, where)
                found.append((prefix, value))
                continue
            if not isinstance(value, dict):
                raise FileFormatError(
                    f"{where}: section {prefix + '/' + str(key)!r} has no ros__parameters mapping"
                )
            walk(value, f"{prefix}/{str(key).strip('/')}")

    walk(data, "")
    return found


def matches(pattern: str, fully_qualified_name: str) -> bool:
    """Whether section ``pattern`` reaches the node ``fully_qualified_name`` (``/ns/node``)."""
    return _match(_tokens(pattern), _tokens(fully_qualified_name))


def _match(pattern: list[str], name: list[str]) -> bool:
    if not pattern:
        return not name
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, name[i:]) for i in range(len(name) + 1))
    return bool(name) and head in ("*", name[0]) and _match(rest, name[1:])


def fully_qualified(node_name: str, namespace: str = "") -> str:
    """``/ns/node`` from a node name and its namespace (``""`` or ``"/"``: the root)."""
    ns = "/".join(_tokens(namespace))
    return f"/{ns}/{node_name}" if ns else f"/{node_name}"


def node_parameters(path: str | Path, node_name: str, namespace: str = "") -> dict:
    """The parameters the params file at ``path`` gives the node ``namespace``/``node_name``.

    ``node_name`` may also be the fully qualified name (``/pack2/ekf_node``).
    """
    where = f"params file {path}"
    fqn = node_name if node_name.startswith("/") else fully_qualified(node_name, namespace)
    values: dict = {}
    for pattern, params in sections(load_yaml_mapping(path, "params file"), where):
        if matches(pattern, fqn):
            values.update(params)
    return values
