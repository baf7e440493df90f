"""``run_node``, the ``main()`` of every node: exit 0 on an end or a signal, 1 in one line on a bad start.

A SIGTERM shuts the context down from a signal handler at any moment, also while the
executor builds its wait set; rcl then refuses the dead context (``RCLError: failed to
initialize wait set``). The node below meets exactly that in a callback, so the outcome does
not depend on timing.
"""

from __future__ import annotations

import pytest
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.task import Future

from dosoc_ros.files import FileFormatError
from dosoc_ros.ros.node_main import run_node, unknown_overrides
from dosoc_ros.ros.parameters import ParamSpec, declare_parameters

pytestmark = pytest.mark.ros


@pytest.fixture
def own_domain(ros_domain, monkeypatch):
    """``run_node`` initialises the default context: keep it on this test's domain."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_domain))
    yield
    rclpy.try_shutdown()


#: Names of the probe nodes destroyed so far.
DESTROYED: list[str] = []


class Probe(Node):
    """Does ``action`` in its first timer callback; records that it was destroyed."""

    def __init__(self, action):
        super().__init__("probe")
        self.action = action
        self.done = Future()
        self.create_timer(0.01, lambda: self.action(self))

    def destroy_node(self) -> None:
        DESTROYED.append(self.get_name())
        super().destroy_node()


def shut_down_then_meet_the_dead_context(node: Probe) -> None:
    node.context.shutdown()  # what rclpy's SIGTERM handler does
    _rclpy.WaitSet(0, 0, 0, 0, 0, 0, node.context.handle)  # raises RCLError, as the executor would


def test_a_context_shut_down_mid_spin_is_a_clean_exit(own_domain):
    DESTROYED.clear()
    assert run_node("probe", lambda: Probe(shut_down_then_meet_the_dead_context), []) == 0
    assert DESTROYED == ["probe"]


def test_until_ends_the_node_with_exit_0(own_domain):
    def finish(node: Probe) -> None:
        node.done.set_result(True)

    assert run_node("probe", lambda: Probe(finish), [], until=lambda node: node.done) == 0


def test_an_error_while_running_is_not_hidden(own_domain):
    def fail(node: Probe) -> None:
        raise RuntimeError("a bug")

    with pytest.raises(RuntimeError, match="a bug"):
        run_node("probe", lambda: Probe(fail), [])


def test_a_bad_file_at_start_is_one_line_and_exit_1(own_domain, capsys):
    def refuse() -> Node:
        raise FileFormatError("cell profile /nowhere/cell.yaml: cannot read\n(No such file)")

    assert run_node("probe_node", refuse, []) == 1
    err = capsys.readouterr().err
    assert err == "probe_node: error: cell profile /nowhere/cell.yaml: cannot read (No such file)\n"


def test_unparsable_ros_arguments_are_one_line_and_exit_1(own_domain, capsys):
    assert run_node("probe_node", lambda: Probe(lambda node: None), ["--ros-args", "-p", "broken"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("probe_node: error: ") and err.count("\n") == 1


class Declaring(Probe):
    """A probe with two parameters declared the project's way (``declare_parameters``)."""

    def __init__(self, action):
        super().__init__(action)
        declare_parameters(
            self,
            [ParamSpec("reinit_gap_s", 600.0, "a double"), ParamSpec("nis_warn", 3.0, "a double")],
        )


def test_an_integer_for_a_double_says_to_write_the_decimal_point(own_domain, capsys):
    args = ["--ros-args", "-p", "reinit_gap_s:=600"]
    assert run_node("probe_node", lambda: Declaring(lambda node: None), args) == 1
    err = capsys.readouterr().err
    hint = "reinit_gap_s takes a double, with a decimal point (600.0, not 600)"
    assert f"expecting type 'DOUBLE'; {hint}" in err
    assert err.count("\n") == 1
    assert (
        run_node("probe_node", lambda: Declaring(lambda node: None), ["--ros-args", "-p", "nis_warn:='3.0'"])
        == 1
    )
    assert (
        "nis_warn takes a double, with a decimal point (600.0, not 600), not in quotes"
        in capsys.readouterr().err
    )


def test_a_misspelt_parameter_is_named_with_what_it_may_mean(own_domain):
    rclpy.init(args=["--ros-args", "-p", "nsi_warn:=3.0", "-p", "nis_warn:=2.0"])
    try:
        node = Declaring(lambda node: None)
        assert unknown_overrides([node]) == {"nsi_warn": ["nis_warn"]}
        assert node.get_parameter("nis_warn").value == 2.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_params_file_with_no_section_for_the_node_is_named(tmp_path):
    from dosoc_ros.ros.node_main import section_applies, unmatched_params_files

    assert section_applies("/**/ekf_node", "/pack2/ekf_node") and section_applies("/**", "/a/b")
    assert section_applies("ekf_node", "/ekf_node") and not section_applies("ekf_node", "/pack2/ekf_node")
    assert section_applies("/*/ekf_node", "/pack2/ekf_node") and not section_applies("/ekf", "/ekf_node")
    wrong, right = tmp_path / "wrong.yaml", tmp_path / "right.yaml"
    wrong.write_text("ekf:\n  ros__parameters:\n    nis_warn: 2.0\n")
    right.write_text("/**/ekf_node:\n  ros__parameters:\n    nis_warn: 2.0\n")
    argv = ["ekf_node", "--ros-args", "--params-file", str(wrong), "--params-file", str(right)]
    assert unmatched_params_files(argv, ["/pack2/ekf_node"]) == {str(wrong): ["ekf"]}
