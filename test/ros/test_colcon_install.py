"""``colcon build`` in a temporary workspace installs executables where ``ros2 run`` looks for them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from node_helpers import REPO

pytestmark = [pytest.mark.ros, pytest.mark.slow]
COLCON = Path(sys.executable).with_name("colcon")
#: Executable -> a line its log prints once it is up.
EXECUTABLES = {
    "cell_sim_node": "simulating a cell",
    "ekf_node": "do_ekf on",
    "residual_node": "residual correction on",
    "estimator_node": "do_ekf on",
}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    if not COLCON.is_file():
        pytest.skip("colcon is not installed (pip install -r requirements-dev.txt)")
    ws = tmp_path_factory.mktemp("ws")
    subprocess.run(
        [str(COLCON), "--log-base", str(ws / "log"), "build", "--paths", str(REPO),
         "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
        cwd=ws, check=True, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return ws


def in_workspace(ws: Path, command: str) -> list[str]:
    """``command`` in bash after sourcing the workspace's ``install/setup.bash``."""
    return ["bash", "-c", f"source {ws / 'install' / 'setup.bash'} && {command}"]


def test_package_prefix_holds_every_executable(workspace):
    out = subprocess.run(
        in_workspace(
            workspace,
            f"{sys.executable} -c \"from ament_index_python.packages import get_package_prefix; "
            "print(get_package_prefix('dosoc_ros'))\"",
        ),
        cwd=workspace, capture_output=True, text=True, check=True, timeout=60,
    )  # fmt: skip
    prefix = Path(out.stdout.strip().splitlines()[-1])
    assert prefix == workspace / "install" / "dosoc_ros"
    lifecycle = ["ekf_lifecycle_node", "residual_lifecycle_node", "estimator_lifecycle_node"]
    for exe in [*EXECUTABLES, *lifecycle]:
        assert os.access(prefix / "lib" / "dosoc_ros" / exe, os.X_OK), exe
    assert (prefix / "share" / "dosoc_ros" / "params" / "ros" / "nasa.params.yaml").is_file()
    assert (prefix / "share" / "dosoc_ros" / "launch" / "pipeline.launch.py").is_file()


@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
def test_installed_executable_starts_like_ros2_run(workspace, ros_domain, exe):
    """get_package_prefix + lib/dosoc_ros/<exe>, run outside the checkout: params come from share/."""
    command = (
        f'exec $({sys.executable} -c "from ament_index_python.packages import get_package_prefix; '
        f"print(get_package_prefix('dosoc_ros'))\")/lib/dosoc_ros/{exe} "
        "--ros-args -p diagnostics_period_s:=0.5"
    )
    env = {**os.environ, "ROS_DOMAIN_ID": str(ros_domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.pop("DOSOC_SHARE_DIR", None)
    proc = subprocess.Popen(
        in_workspace(workspace, command), cwd=workspace, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    lines: list[str] = []
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if EXECUTABLES[exe] in line:
                break
        assert any(EXECUTABLES[exe] in line for line in lines), "".join(lines)
        if exe == "ekf_node":  # the cell profile and Q/R file were found in the installed share/
            assert str(workspace / "install" / "dosoc_ros" / "share" / "dosoc_ros" / "params") in "".join(
                lines
            )
        time.sleep(1.0)  # past start-up: an interrupt during DDS discovery crashed it once (SIGSEGV)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0, "".join(lines) + (proc.stdout.read() or "")
