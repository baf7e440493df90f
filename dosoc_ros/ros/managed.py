"""Managed (lifecycle) nodes: the ROS 2 node state machine around a node's work.

A node's work is four steps that a plain node runs back to back in its constructor and a
lifecycle node runs one per transition (``lifecycle_msgs/srv/ChangeState``):

- ``configure_work(make_publisher)``: load and validate the files, build the estimator,
  create the publishers (lifecycle publishers here: they publish only while active);
- ``activate_work()``: create the subscriptions and timers;
- ``deactivate_work()``: destroy them again (and save what must survive, the EKF state file);
- ``cleanup_work()``: destroy the publishers and free the estimator or model.

A configure step that meets a bad file or value fails the transition (the node stays
unconfigured) and logs one line naming it, where the plain node would refuse to start.
Shutdown from any state, and destroying the node, deactivate and clean up what is still up.
"""

from __future__ import annotations

from lifecycle_msgs.msg import State
from rclpy.lifecycle import LifecycleNode, LifecyclePublisher, LifecycleState, TransitionCallbackReturn

from dosoc_ros.ros.node_main import STARTUP_ERRORS
from dosoc_ros.ros.parameters import ParamSpec, declare_parameters

#: The primary states this node tracks, by ``lifecycle_msgs/msg/State`` id.
UNCONFIGURED = State.PRIMARY_STATE_UNCONFIGURED
INACTIVE = State.PRIMARY_STATE_INACTIVE
ACTIVE = State.PRIMARY_STATE_ACTIVE


class ManagedNode(LifecycleNode):
    """A lifecycle node whose subclass (a node's work mixin) provides the four work steps."""

    def __init__(self, name: str, specs: list[ParamSpec], **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.params = declare_parameters(self, specs)
        self.work_state = UNCONFIGURED
        #: Why the last configure failed (one line, naming the file or parameter), else ``None``.
        self.configure_error: str | None = None

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load and validate; a bad file fails the transition, naming it."""
        try:
            self.configure_work(self.create_lifecycle_publisher)
        except STARTUP_ERRORS as exc:
            self.configure_error = " ".join(str(exc).split()) or type(exc).__name__
            self.get_logger().error(f"configure failed: {self.configure_error}")
            self.cleanup_work()
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        self.work_state = INACTIVE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Subscribe and start the timers; the lifecycle publishers start publishing."""
        self.activate_work()
        self.work_state = ACTIVE
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop taking input and save what must survive; the publishers go quiet."""
        self.deactivate_work()
        self.work_state = INACTIVE
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy the publishers and free the estimator or model."""
        self.cleanup_work()
        self.work_state = UNCONFIGURED
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """From any state: deactivate and clean up whatever is still up."""
        self.wind_down()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: clean up and go back to unconfigured."""
        self.get_logger().error("a transition failed with an exception; cleaning up")
        self.wind_down()
        return TransitionCallbackReturn.SUCCESS

    def wind_down(self) -> None:
        """Deactivate if active, clean up if configured (idempotent)."""
        if self.work_state == ACTIVE:
            self.deactivate_work()
            self.work_state = INACTIVE
        if self.work_state == INACTIVE:
            self.cleanup_work()
            self.work_state = UNCONFIGURED

    def destroy_publisher(self, publisher) -> bool:
        """Destroy a publisher, lifecycle or not (a lifecycle one also leaves the managed set)."""
        if isinstance(publisher, LifecyclePublisher):
            return self.destroy_lifecycle_publisher(publisher)
        return super().destroy_publisher(publisher)

    def destroy_node(self) -> None:
        """Wind down (so the EKF state file is saved), then destroy."""
        self.wind_down()
        super().destroy_node()

    # The work steps, provided by the node's work mixin.
    def configure_work(self, make_publisher) -> None:
        raise NotImplementedError

    def activate_work(self) -> None:
        raise NotImplementedError

    def deactivate_work(self) -> None:
        raise NotImplementedError

    def cleanup_work(self) -> None:
        raise NotImplementedError
