"""Launch files: they compile, and name only installed executables, declared parameters and shipped files.

``launch`` and ``launch_ros`` are not on PyPI, so here the files are read, not run: every
``Node`` names an executable that setup.py installs and only parameters that node declares,
every path under ``params/``, ``bags/`` or ``launch/`` is a shipped (installed) file, every
``LaunchConfiguration`` is declared, every argument an include passes is declared by the
included file, and every name imported is one of launch's Jazzy API. Where launch_ros is
installed, ``generate_launch_description()`` is also called. The player's remaps are applied
to a real ``bag_player_node`` in a namespace.
"""

from __future__ import annotations

import ast
import distutils.core  # setuptools' copy (imported first): run_setup reads setup() without running it
import importlib.util
from pathlib import Path

import pytest
import setuptools  # noqa: F401
from node_helpers import REPO, overrides

from dosoc_ros.ros.estimator_node import NODE_NAMES as ESTIMATOR_NODES
from dosoc_ros.ros.node_parameters import BY_NODE

pytestmark = pytest.mark.ros
LAUNCH_FILES = sorted((REPO / "launch").glob("*.launch.py"))
#: Names the launch files may import: launch's and launch_ros's API as ROS 2 Jazzy documents it.
LAUNCH_API = {
    "launch": {"LaunchDescription"},
    "launch.actions": {
        "DeclareLaunchArgument", "EmitEvent", "GroupAction", "IncludeLaunchDescription", "LogInfo",
        "OpaqueFunction", "RegisterEventHandler", "TimerAction",
    },
    "launch.conditions": {"IfCondition", "UnlessCondition"},
    "launch.events": {"matches_action"},
    "launch.launch_description_sources": {"PythonLaunchDescriptionSource"},
    "launch.substitutions": {"LaunchConfiguration", "PathJoinSubstitution", "PythonExpression"},
    "launch_ros.actions": {"LifecycleNode", "Node"},
    "launch_ros.event_handlers": {"OnStateTransition"},
    "launch_ros.events.lifecycle": {"ChangeState"},
    "launch_ros.parameter_descriptions": {"ParameterValue"},
    "launch_ros.substitutions": {"FindPackageShare"},
    "lifecycle_msgs.msg": {"Transition"},
}  # fmt: skip
#: Executables that run several nodes in one process, by the node names they run.
COMPOSED = {"estimator_node": ESTIMATOR_NODES}
#: Keyword arguments of launch_ros's Node (and the ExecuteProcess ones used here).
NODE_KEYWORDS = {
    "package", "executable", "name", "namespace", "parameters", "remappings", "arguments",
    "ros_arguments", "output", "condition", "emulate_tty", "respawn", "respawn_delay",
}  # fmt: skip


@pytest.fixture(scope="module")
def distribution():
    """setup.py's distribution (console scripts, data files), read without building anything."""
    return distutils.core.run_setup(str(REPO / "setup.py"), stop_after="init")


@pytest.fixture(scope="module")
def installed(distribution) -> set[str]:
    """Every file setup.py installs, as its path in the repository."""
    return {src for _, sources in distribution.data_files for src in sources}


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == name
    ]


def _keyword(call: ast.Call, key: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == key), None)


def _literal(node: ast.expr | None, module: ast.Module) -> object:
    """A constant, or a module-level constant named by ``node``."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        for stmt in module.body:
            if isinstance(stmt, ast.Assign) and any(getattr(t, "id", None) == node.id for t in stmt.targets):
                return ast.literal_eval(stmt.value)
    raise AssertionError(f"line {node.lineno}: not a literal: {ast.unparse(node)}")


def _node_calls(tree: ast.Module) -> list[tuple[ast.Call, str]]:
    """Every Node or LifecycleNode action and its executable."""
    calls = _calls(tree, "Node") + _calls(tree, "LifecycleNode")
    return [(call, _literal(_keyword(call, "executable"), tree)) for call in calls]


def _declared(tree: ast.Module) -> set[str]:
    return {_literal(c.args[0], tree) for c in _calls(tree, "DeclareLaunchArgument")}


def test_the_launch_files_are_there_and_compile():
    assert {p.name for p in LAUNCH_FILES} >= {"pipeline.launch.py", "multi_pack.launch.py"}
    for path in LAUNCH_FILES:
        code = compile(path.read_text(encoding="utf-8"), str(path), "exec")
        assert "generate_launch_description" in code.co_names, path.name


def test_setup_installs_them_to_share_launch(distribution):
    files = dict(distribution.data_files)["share/dosoc_ros/launch"]
    assert sorted(files) == [f"launch/{p.name}" for p in LAUNCH_FILES]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_imports_are_launch_api(path):
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.Import):
            pytest.fail(f"{path.name}:{node.lineno}: import names from modules, as launch files do")
        if isinstance(node, ast.ImportFrom):
            names = {alias.name for alias in node.names}
            assert names <= LAUNCH_API.get(node.module, set()), f"{path.name}:{node.lineno}: {names}"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_nodes_are_installed_executables_with_declared_parameters(path, distribution):
    tree = _tree(path)
    scripts = {line.split("=")[0].strip() for line in distribution.entry_points["console_scripts"]}
    for call, exe in _node_calls(tree):
        assert {k.arg for k in call.keywords} <= NODE_KEYWORDS, ast.unparse(call)
        assert _literal(_keyword(call, "package"), tree) == "dosoc_ros"
        assert exe in scripts, f"{path.name}: {exe} is not a console script of setup.py"
        base = exe.replace("_lifecycle", "")
        if base in COMPOSED:  # a name would rename every node of the process to it
            assert _keyword(call, "name") is None, f"{path.name}: {exe} must not be given a name"
        declared = {spec.name for node in COMPOSED.get(base, (base,)) for spec in BY_NODE[node]}
        params = _keyword(call, "parameters")
        for entry in params.elts if params is not None else []:
            if isinstance(entry, ast.Dict):
                keys = {_literal(k, tree) for k in entry.keys}
                assert keys <= declared, f"{path.name}: {exe} does not declare {keys - declared}"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_named_files_are_shipped(path, installed):
    """Paths under params/, bags/ and launch/ exist and are installed, whole or as a folder."""
    tree = _tree(path)
    named = [
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.endswith(".yaml")
    ]
    for join in _calls(tree, "PathJoinSubstitution"):
        parts = [p.value for p in join.args[0].elts if isinstance(p, ast.Constant)]
        named.append("/".join(parts))
    named += [
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and str(node.value).startswith(("bags/", "params/"))
    ]
    assert named
    for name in named:
        hits = [f for f in installed if f == name or f.startswith(f"{name}/") or f.endswith(f"/{name}")]
        assert hits, f"{path.name}: {name!r} is not a file or folder setup.py installs"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_configuration_is_declared(path):
    tree = _tree(path)
    used = {_literal(c.args[0], tree) for c in _calls(tree, "LaunchConfiguration")}
    assert used <= _declared(tree), f"{path.name}: undeclared {used - _declared(tree)}"


def test_includes_pass_only_declared_arguments():
    found = 0
    for path in LAUNCH_FILES:
        tree = _tree(path)
        for include in _calls(tree, "IncludeLaunchDescription"):
            target = next(
                c.value
                for c in ast.walk(include)
                if isinstance(c, ast.Constant) and str(c.value).endswith(".launch.py")
            )
            arguments = _keyword(include, "launch_arguments").func.value  # {...}.items()
            passed = {_literal(k, tree) for k in arguments.keys}
            declared = _declared(_tree(REPO / "launch" / target))
            assert passed <= declared, f"{path.name} -> {target}: {passed - declared}"
            found += 1
    assert found


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is None, reason="launch_ros is not installed")
@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_description_builds(path):
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.generate_launch_description().entities


def test_player_remaps_put_the_played_topics_in_the_namespace(ros_context):
    """The remaps pipeline.launch.py gives bag_player_node move the bag's absolute topics."""
    from dosoc_ros.ros.bag_player_node import BagPlayerNode

    played = _literal(ast.Name(id="PLAYED_TOPICS", lineno=0), _tree(REPO / "launch" / "pipeline.launch.py"))
    remaps = [arg for topic in played for arg in ("-r", f"/{topic}:={topic}")]
    player = BagPlayerNode(
        context=ros_context,
        namespace="pack2",
        cli_args=["--ros-args", *remaps],
        parameter_overrides=overrides(bag="bags/nasa_B0005"),
    )
    try:
        names = {pub.topic_name for pub in player.publishers_by_topic.values()}
        assert names == {f"/pack2/{topic}" for topic in played}
    finally:
        player.destroy_node()
