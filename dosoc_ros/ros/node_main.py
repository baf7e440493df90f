"""The ``main()`` of every node executable: start, spin, shut down, one exit-code convention.

One executable may run several nodes (the one-process estimator): ``make_node`` then returns
them all, and they share the one ``SingleThreadedExecutor``; they are destroyed in reverse
order of the list.

Exit 0 when the node ends by itself or on SIGINT or SIGTERM; exit 1 with one line on stderr
naming the problem when the ROS arguments, a parameter or a file keep the node from
starting. A SIGTERM shuts the context down from a signal handler, so the executor may meet
the dead context between two of its own checks (``RCLError: failed to initialize wait
set``): once the context is down, whatever spin raised counts as that signal.
"""

from __future__ import annotations

import difflib
import itertools
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
import yaml
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

#: What keeps a node from starting: bad files and values (``FileFormatError`` is a
#: ``ValueError``), unreadable paths, rejected parameters and invalid names.
STARTUP_ERRORS = (ValueError, OSError, ParameterException, NameValidationException)


def run_node(
    name: str,
    make_node: Callable[[], Node | Sequence[Node]],
    args: list[str] | None = None,
    *,
    until: Callable[[Node], Future | None] | None = None,
    linger_s: float = 0.0,
) -> int:
    """Run the node (or nodes) ``make_node()`` builds until a signal, or until ``until(node)``
    completes (``node``: the first of them).

    ``linger_s``: after ``until`` completed, wait this long before the node goes, so that
    reliable writers hand their last samples over. Returns the exit code.
    """
    try:
        rclpy.init(args=args)
    except Exception as exc:  # unparsable --ros-args: rcl says why
        return _refused(name, exc)
    context = rclpy.get_default_context()
    executor = SingleThreadedExecutor(context=context)
    nodes: list[Node] = []
    code = 0
    try:
        made = make_node()
        nodes = [made] if isinstance(made, Node) else list(made)
        warn_unknown_overrides(nodes)
        warn_unmatched_params_files(nodes, sys.argv if args is None else args)
        for node in nodes:
            executor.add_node(node)
        done = until(nodes[0]) if until is not None else None
        if done is None:
            executor.spin()
        else:
            executor.spin_until_future_complete(done)
            time.sleep(linger_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not context.ok():
            pass  # a signal shut the context down while the node started or spun
        elif not nodes and isinstance(exc, STARTUP_ERRORS):
            code = _refused(name, exc)
        else:
            raise
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return code


def unknown_overrides(nodes: Sequence[Node]) -> dict[str, list[str]]:
    """Parameters given (``-p``, a params file section that reached the process) that no node of
    the process declares, each with the declared names it may have meant. rclpy ignores them
    silently, so a misspelt ``-p nsi_warn:=3`` would run with the default.

    rclpy keeps the overrides in ``Node._parameter_overrides`` only (read here, never changed).
    """
    declared = sorted({name for node in nodes for name in node.list_parameters([], 0).names})
    given = {name for node in nodes for name in getattr(node, "_parameter_overrides", {})}
    return {
        name: difflib.get_close_matches(name, declared, n=3)
        for name in sorted(given)
        if not any(node.has_parameter(name) for node in nodes)
    }


def warn_unknown_overrides(nodes: Sequence[Node]) -> None:
    """One WARN per parameter no node of the process has (:func:`unknown_overrides`)."""
    for name, close in unknown_overrides(nodes).items():
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        nodes[0].get_logger().warning(
            f"parameter {name} was given but this node has none by that name: ignored{hint}"
        )


def params_file_sections(argv: Sequence[str]) -> dict[str, list[str]]:
    """The top-level keys of each ``--params-file`` among the ROS arguments (files rcl read)."""
    out: dict[str, list[str]] = {}
    for flag, path in itertools.pairwise(argv):
        if flag == "--params-file":
            try:
                data = yaml.safe_load(Path(path).read_text())
            except (OSError, yaml.YAMLError):
                continue  # rcl has refused it already, or will say why
            out[path] = [str(k) for k in data] if isinstance(data, dict) else []
    return out


def section_applies(key: str, fully_qualified_name: str) -> bool:
    """Whether a params file section ``key`` reaches a node, by ROS 2's wildcards (``/**``: any
    namespaces, ``*``: one name); a key without a leading slash is the node's full name."""
    pattern = ""
    for token in key.lstrip("/").split("/"):
        pattern += "(/[^/]+)*" if token == "**" else "/[^/]+" if token == "*" else "/" + re.escape(token)
    return re.fullmatch(pattern, fully_qualified_name) is not None


def unmatched_params_files(argv: Sequence[str], names: Sequence[str]) -> dict[str, list[str]]:
    """Params files none of whose sections reaches any of the nodes ``names`` (fully qualified),
    with their sections: ROS applies none of such a file, silently."""
    return {
        path: keys
        for path, keys in params_file_sections(argv).items()
        if not any(section_applies(k, n) for k in keys for n in names)
    }


def warn_unmatched_params_files(nodes: Sequence[Node], argv: Sequence[str]) -> None:
    """One WARN per params file that holds no section for this process's nodes."""
    names = [node.get_fully_qualified_name() for node in nodes]
    for path, keys in unmatched_params_files(argv, names).items():
        nodes[0].get_logger().warning(
            f"params file {path} has no section for {', '.join(names)} (its sections: "
            f"{', '.join(keys) or 'none'}): none of it applies; key a section /**/{nodes[0].get_name()}"
        )


def _refused(name: str, exc: BaseException) -> int:
    message = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{name}: error: {message}", file=sys.stderr)
    return 1
