"""Message layout (one name per value), the info and echo tools, and the ROS 2 launch file."""
from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cupball_core.topics import batch_names, split_batch
from cupball_ros.ros_io import decode, encode
from synthetic import write_recording

STATES = ["x", "xdot", "phi", "phidot", "x_ref", "xdot_ref", "F"]
REPO = Path(__file__).resolve().parents[1]
BRINGUP = REPO / "ros_ws" / "src" / "cupball_bringup"


def test_joint_state_names_every_value():
    v = np.arange(70.0).reshape(10, 7)
    msg = encode(3, 10_000_000, STATES, v)
    assert len(msg.name) == len(msg.position) == 70
    assert msg.name[:2] == ["run0/x", "run0/xdot"] and msg.name[7] == "run1/x" and msg.name[-1] == "run9/F"
    np.testing.assert_array_equal(decode(msg), v)
    assert split_batch(msg.name, msg.position)[0] == STATES
    one = encode(0, 10_000_000, STATES, v[:1])
    assert list(one.name) == STATES                       # a batch of one: a plain JointState
    np.testing.assert_array_equal(decode(one), v[:1])
    assert batch_names(["u"], 2) == ["run0/u", "run1/u"]


def test_inconsistent_layout_is_refused():
    with pytest.raises(ValueError, match="7 names and 70 positions"):   # the old layout
        split_batch(STATES, np.zeros(70))
    with pytest.raises(ValueError, match="not the run-major layout"):
        split_batch(["run0/x", "run1/xdot"], np.zeros(2))


def test_info_command(tmp_path):
    bag = write_recording(tmp_path / "bag", runs=10, steps=100)
    r = subprocess.run([sys.executable, "-m", "cupball_bringup.info", str(bag)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Status:    complete" in r.stdout and "Duration:  1.000 s" in r.stdout
    assert re.search(r"/cupball/controller/command\s+sensor_msgs/msg/JointState\s+100 msgs", r.stdout)
    assert "controller: ofc" in r.stdout
    data = (bag / "bag_0.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    r = subprocess.run([sys.executable, "-m", "cupball_bringup.info", str(tmp_path / "cut.mcap")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "Status:    truncated" in r.stdout


@pytest.mark.graph
def test_echo_prints_decoded_messages_of_a_running_graph(tmp_path):
    from cupball_bringup.launch import DomainLease, run_graph

    lease = DomainLease()
    domain = lease.domain_id
    lease.release()
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    echo = subprocess.Popen([sys.executable, "-m", "cupball_bringup.echo", "--domain", str(domain),
                             "/cupball/plant/state", "--count", "3"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(1.5)
    out = {}
    t = threading.Thread(target=lambda: out.update(r=run_graph(tmp_path / "bag", "full", 4, 2, 0,
                                                                 domain_id=domain)))
    t.start()
    try:
        stdout, stderr = echo.communicate(timeout=60)
    finally:
        if echo.poll() is None:                              # a failure here must not leave it
            echo.kill()                                      # running into later tests
            echo.communicate()
        t.join()
    assert echo.returncode == 0, stderr[-2000:]
    assert out["r"].domain_id == domain
    assert "/cupball/plant/state t = 0.000 s, 2 run(s) x ['x', 'xdot', 'phi', 'phidot', 'x_ref', 'xdot_ref', 'F']" in stdout
    assert "-0.25" in stdout                                 # the start position, decoded


def test_launch_file_compiles_and_names_what_exists():
    src = (BRINGUP / "launch" / "cupball.launch.py").read_text()
    tree = ast.parse(src)                                    # compiles (launch_ros is not installed here)
    compile(src, "cupball.launch.py", "exec")
    ns = {}
    for node in tree.body:                                   # the constant tables, evaluated
        if isinstance(node, ast.Assign) and node.targets[0].id in ("NODES", "OFC_CONTROLLER", "POLICY_CONTROLLER"):
            ns[node.targets[0].id] = ast.literal_eval(node.value)
    pairs = [*ns["NODES"], ns["OFC_CONTROLLER"], ns["POLICY_CONTROLLER"]]
    for pkg, exe in pairs:
        setup = (REPO / "ros_ws" / "src" / pkg / "setup.py").read_text()
        assert re.search(rf'"{exe} = [\w.]+:main"', setup), (pkg, exe)
    # the same node classes as the Python launcher
    from cupball_bringup import launch

    classes = {*launch.NODES.values(), *launch.CONTROLLER_NODES.values(), launch.POLICY_NODE}
    for pkg, exe in pairs:
        setup = (REPO / "ros_ws" / "src" / pkg / "setup.py").read_text()
        module = re.search(rf'"{exe} = ([\w.]+):main"', setup).group(1)
        assert any(c.startswith(module + ":") for c in classes), module
    # the files it names exist: the shipped parameter file (installed as share/cupball_core/config)
    assert "\"config\", \"cupball.yaml\"" in src
    core_setup = (REPO / "ros_ws" / "src" / "cupball_core" / "setup.py").read_text()
    assert '"/config", glob(PACKAGE + "/*.yaml")' in core_setup
    assert (REPO / "ros_ws" / "src" / "cupball_core" / "cupball_core" / "cupball.yaml").exists()
    assert '("share/" + PACKAGE + "/launch", ["launch/cupball.launch.py"])' in (BRINGUP / "setup.py").read_text()
