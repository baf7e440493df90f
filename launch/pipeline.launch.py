"""One SOC pipeline: ``ekf_node`` and ``residual_node``, optionally a source and a recorder.

    ros2 launch dosoc_ros pipeline.launch.py namespace:=pack2
    ros2 launch dosoc_ros pipeline.launch.py params_file:=/path/to/pack.params.yaml n_cells:=16 sim:=false
    ros2 launch dosoc_ros pipeline.launch.py sim:=false play:=true bag:=bags/nasa_B0018 record:=true
    ros2 launch dosoc_ros pipeline.launch.py managed:=true autostart:=false
    ros2 launch dosoc_ros pipeline.launch.py one_process:=true

Every node runs in ``namespace`` (its topics are relative, so the whole pipeline moves with
it) and reads ``params_file``, whose sections are keyed ``/**/<node>`` so they reach the
nodes in any namespace. ``n_cells`` (the pack size) overrides the file for the EKF node and
the simulator; a NASA replay is one cell, so packs need a synthetic source or a real driver
(``sim:=false``). The source is ``cell_sim_node`` (``sim``, default on) or
``bag_player_node`` (``play``), whose recorded absolute topics are remapped into the
namespace. ``record:=true`` adds ``recorder_node`` writing the default topics to
``bag_output`` (empty: a dated folder in the working directory). The source starts once the
nodes that must hear its first sample are up: the EKF, the recorder where there is one, and
the simulator also the residual stage (or, recording, the recorder's ``battery/state``).

``managed:=true`` runs the estimators as lifecycle nodes (``ekf_lifecycle_node``,
``residual_lifecycle_node``, same node names); with ``autostart`` (default on) the launch
configures them and activates each once it is inactive, else they wait unconfigured for a
lifecycle manager or ``ros2 lifecycle set``.

``one_process:=true`` runs both estimators in one process instead (``estimator_node``, or
``estimator_lifecycle_node`` with ``managed``): same node names, parameters and topics, the
EKF output handed to the residual stage in memory. Its action has no ``name`` (that would
rename both nodes of the process). launch_ros's ``LifecycleNode`` action drives one node per
process, so with ``one_process`` and ``managed`` the two lifecycle nodes wait unconfigured
whatever ``autostart`` says: configure and activate them with ``ros2 lifecycle set`` or a
lifecycle manager.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, RegisterEventHandler
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

PACKAGE = "dosoc_ros"
#: Topics a bag of ``dosoc bag from-nasa`` or the recorder holds under absolute names.
PLAYED_TOPICS = ("battery/measurement", "battery/soc_truth")


def arguments() -> list[DeclareLaunchArgument]:
    """The launch arguments, each with its default and what it does."""
    default_params = PathJoinSubstitution([FindPackageShare(PACKAGE), "params", "ros", "nasa.params.yaml"])
    return [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of every node"),
        DeclareLaunchArgument(
            "params_file", default_value=default_params, description="ROS params file of the nodes"
        ),
        DeclareLaunchArgument("n_cells", default_value="1", description="cells of the pack (EKF, simulator)"),
        DeclareLaunchArgument("managed", default_value="false", description="estimators as lifecycle nodes"),
        DeclareLaunchArgument(
            "one_process",
            default_value="false",
            description="EKF and residual node in one process (estimator_node; lowest latency)",
        ),
        DeclareLaunchArgument(
            "autostart", default_value="true", description="managed: configure and activate at launch"
        ),
        DeclareLaunchArgument("sim", default_value="true", description="start cell_sim_node as the source"),
        DeclareLaunchArgument("play", default_value="false", description="start bag_player_node"),
        DeclareLaunchArgument("bag", default_value="bags/nasa_B0005", description="bag the player plays"),
        DeclareLaunchArgument("play_rate", default_value="1000.0", description="player speed factor"),
        DeclareLaunchArgument("record", default_value="false", description="start recorder_node"),
        DeclareLaunchArgument(
            "bag_output", default_value="", description="bag directory the recorder creates"
        ),
    ]


def flags(*want: tuple[LaunchConfiguration, bool]) -> IfCondition:
    """True when each boolean launch argument has the value paired with it."""
    parts: list = []
    for argument, value in want:
        parts += [" and " if parts else "", "('", argument, f"'.lower() in ('true', '1')) == {value}"]
    return IfCondition(PythonExpression(parts))


def estimator_flags() -> tuple[LaunchConfiguration, LaunchConfiguration]:
    """The ``managed`` and ``one_process`` arguments, which choose the estimators' executables."""
    return LaunchConfiguration("managed"), LaunchConfiguration("one_process")


def estimators(namespace, params_file, n_cells) -> list:
    """The EKF and residual nodes: two processes (plain, or ``managed`` lifecycle nodes with their
    autostart) or, with ``one_process``, one."""
    managed_arg, one_process_arg = estimator_flags()
    plain = flags((managed_arg, False), (one_process_arg, False))
    managed = flags((managed_arg, True), (one_process_arg, False))
    lifecycle = [
        LifecycleNode(
            package=PACKAGE,
            executable="ekf_lifecycle_node",
            name="ekf_node",
            namespace=namespace,
            parameters=[params_file, {"n_cells": n_cells}],
            output="screen",
            condition=managed,
        ),
        LifecycleNode(
            package=PACKAGE,
            executable="residual_lifecycle_node",
            name="residual_node",
            namespace=namespace,
            parameters=[params_file],
            output="screen",
            condition=managed,
        ),
    ]
    return [
        Node(
            package=PACKAGE,
            executable="ekf_node",
            name="ekf_node",
            namespace=namespace,
            parameters=[params_file, {"n_cells": n_cells}],
            output="screen",
            condition=plain,
        ),
        Node(
            package=PACKAGE,
            executable="residual_node",
            name="residual_node",
            namespace=namespace,
            parameters=[params_file],
            output="screen",
            condition=plain,
        ),
        *lifecycle,
        *(action for node in lifecycle for action in autostart(node)),
        *one_process_estimator(namespace, params_file, n_cells),
    ]


def one_process_estimator(namespace, params_file, n_cells) -> list:
    """``estimator_node`` (or, ``managed``, ``estimator_lifecycle_node``: left unconfigured).

    No ``name``: it would rename both nodes of the process. The ``n_cells`` override then goes to
    every node of the process (``/**``); only the EKF node declares it.
    """
    managed_arg, one_process_arg = estimator_flags()
    managed = flags((managed_arg, True), (one_process_arg, True))
    return [
        Node(
            package=PACKAGE,
            executable="estimator_node",
            namespace=namespace,
            parameters=[params_file, {"n_cells": n_cells}],
            output="screen",
            condition=flags((managed_arg, False), (one_process_arg, True)),
        ),
        Node(
            package=PACKAGE,
            executable="estimator_lifecycle_node",
            namespace=namespace,
            parameters=[params_file, {"n_cells": n_cells}],
            output="screen",
            condition=managed,
        ),
        LogInfo(
            msg="one_process with managed: /ekf_node and /residual_node wait unconfigured "
            "(autostart drives one lifecycle node per process); use ros2 lifecycle set",
            condition=managed,
        ),
    ]


def autostart(node: LifecycleNode) -> list:
    """Configure ``node`` at launch, and activate it when that configure succeeded (only with
    ``managed`` and ``autostart``, not ``one_process``; a later deactivate is left alone)."""
    managed_arg, one_process_arg = estimator_flags()
    condition = flags((managed_arg, True), (one_process_arg, False), (LaunchConfiguration("autostart"), True))

    def change(transition_id: int) -> EmitEvent:
        return EmitEvent(
            event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition_id),
            condition=condition,
        )

    return [
        RegisterEventHandler(
            OnStateTransition(
                target_lifecycle_node=node,
                start_state="configuring",
                goal_state="inactive",
                entities=[change(Transition.TRANSITION_ACTIVATE)],
            ),
            condition=condition,
        ),
        change(Transition.TRANSITION_CONFIGURE),
    ]


def simulators(namespace, params_file, n_cells) -> list[Node]:
    """``cell_sim_node``, which starts only once every node that must hear its first sample is up.

    Its measurements need the EKF (and the recorder: ``record``); the residual stage of two
    processes hears the EKF's first output only once it subscribes to ``battery/ekf/output``, and
    the recorder records ``battery/state`` only once it has found and subscribed to it. So it
    waits for those subscribers, by case: one action per case, chosen by its condition.
    """
    sim, record, one_process = (
        LaunchConfiguration("sim"),
        LaunchConfiguration("record"),
        LaunchConfiguration("one_process"),
    )
    cases = [
        (flags((sim, True), (record, True)), 2, ["battery/state"]),
        (flags((sim, True), (record, False), (one_process, False)), 1, ["battery/ekf/output"]),
        (flags((sim, True), (record, False), (one_process, True)), 1, []),
    ]
    return [
        Node(
            package=PACKAGE,
            executable="cell_sim_node",
            name="cell_sim_node",
            namespace=namespace,
            parameters=[
                params_file,
                {"n_cells": n_cells, "wait_for_subscribers": subscribers},
                # an empty list has no parameter type: the no-topics case leaves the default
                *([{"wait_for_topics": topics}] if topics else []),
            ],
            output="screen",
            condition=condition,
        )
        for condition, subscribers, topics in cases
    ]


def sources_and_recorder(namespace, params_file, n_cells) -> list[Node]:
    """The optional simulator, bag player and recorder."""
    record = LaunchConfiguration("record")
    return [
        *simulators(namespace, params_file, n_cells),
        Node(
            package=PACKAGE,
            executable="bag_player_node",
            name="bag_player",
            namespace=namespace,
            parameters=[
                {
                    "bag": LaunchConfiguration("bag"),
                    "rate": ParameterValue(LaunchConfiguration("play_rate"), value_type=float),
                    "max_gap_s": 5.0,
                    # the EKF, and the recorder where there is one
                    "wait_for_subscribers": ParameterValue(
                        PythonExpression(["2 if '", record, "'.lower() in ('true', '1') else 1"]),
                        value_type=int,
                    ),
                }
            ],
            remappings=[(f"/{topic}", topic) for topic in PLAYED_TOPICS],
            output="screen",
            condition=IfCondition(LaunchConfiguration("play")),
        ),
        Node(
            package=PACKAGE,
            executable="recorder_node",
            name="recorder",
            namespace=namespace,
            parameters=[{"output": ParameterValue(LaunchConfiguration("bag_output"), value_type=str)}],
            output="screen",
            condition=IfCondition(LaunchConfiguration("record")),
        ),
    ]


def generate_launch_description() -> LaunchDescription:
    namespace = LaunchConfiguration("namespace")
    params_file = LaunchConfiguration("params_file")
    n_cells = ParameterValue(LaunchConfiguration("n_cells"), value_type=int)
    return LaunchDescription(
        [
            *arguments(),
            *estimators(namespace, params_file, n_cells),
            *sources_and_recorder(namespace, params_file, n_cells),
        ]
    )
