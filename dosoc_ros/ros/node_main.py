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
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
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


def _refused(name: str, exc: BaseException) -> int:
    message = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{name}: error: {message}", file=sys.stderr)
    return 1
