"""Integration tests on the topic graph (multi-process and single-process layouts)."""
import atexit
import os
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cupball_experiments.batch import simulate
from cupball_bringup.launch import GraphError, run_graph
from cupball_core.recording import read_messages, read_recording
from cupball_core.topics import COMMAND_TOPIC
from cupball_core.scenario import Scenario

pytestmark = pytest.mark.graph

LOOP = {"/clock": "rosgraph_msgs/msg/Clock", "/cupball/plant/state": "sensor_msgs/msg/JointState",
        "/cupball/sensor/observation": "sensor_msgs/msg/JointState",
        "/cupball/estimator/estimate": "sensor_msgs/msg/JointState",
        "/cupball/controller/command": "sensor_msgs/msg/JointState"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One block-4 run of 3 runs per layout (rigid model, seed 7), shared by the tests below."""
    base = tmp_path_factory.mktemp("graph")
    return {layout: run_graph(base / layout, "rigid", 4, 3, 7, single_process=(layout == "single")).bag_dir
            for layout in ("multi", "single")}


@pytest.mark.parametrize("layout", ["multi", "single"])
def test_graph_equals_batch_simulator(recorded, config, layout):
    rec = read_recording(recorded[layout])
    ref = simulate(Scenario(config, "rigid", 4), runs=3, seed=7)
    assert rec.complete
    for key in ("x", "y", "xhat", "u"):
        got, want = getattr(rec, key), getattr(ref, key)
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-12, key  # the bound; observed: exactly 0


@pytest.mark.parametrize("layout", ["multi", "single"])
def test_topics_types_counts_and_stamps(recorded, layout):
    from mcap.reader import make_reader

    path = next(Path(recorded[layout]).glob("*.mcap"))
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == "ros2"
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == {**LOOP, "/cupball/run_info": "std_msgs/msg/String"}  # + the recorder's own
    assert all(c.message_encoding == "cdr" and "topic_type_hash" in c.metadata
               and "offered_qos_profiles" in c.metadata for c in summary.channels.values())
    assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
    messages, _, complete = read_messages(recorded[layout])
    n_steps = 186
    dt_ns = 10_000_000
    for topic, msgs in messages.items():
        expected = n_steps if topic.endswith("command") else n_steps + 1
        stamps = [t for t, _ in msgs]
        assert len(msgs) == expected, topic                        # nothing dropped or doubled
        assert stamps == [k * dt_ns for k in range(expected)], topic  # k*dt, no gaps
    assert complete


def test_recording_opens_with_rosbags(recorded):
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(recorded["multi"])]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/cupball/plant/state"] == 187 and counts["/cupball/controller/command"] == 186
        conn = next(c for c in reader.connections if c.topic == "/cupball/plant/state")
        _, stamp, raw = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(raw, conn.msgtype)
        assert list(msg.name)[:3] == ["run0/x", "run0/xdot", "run0/phi"] and stamp == 0
        assert len(msg.name) == len(msg.position) == 3 * 7


def test_run_info_is_recorded(recorded, config):
    rec = read_recording(recorded["single"])
    info = rec.run_info
    assert (info["internal_model"], info["block"], info["runs"], info["seed"]) == ("rigid", 4, 3, 7)
    assert info["parameters"] == config.to_flat() and info["software_version"]


def test_replay_controller_reproduces_recorded_commands(recorded, cupball_graph):
    source = read_recording(recorded["single"])
    rec = cupball_graph(internal_model="rigid", block=4, runs=3, seed=7, controller="replay",
                        parameters={"replay.recording": str(recorded["single"])})
    assert rec.run_info["controller"] == "replay"
    np.testing.assert_array_equal(rec.u, source.u)
    np.testing.assert_array_equal(rec.x, source.x)  # same seed, same commands: same plant


def test_user_controller_by_module_path(cupball_graph, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parent) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    rec = cupball_graph(runs=1, block=4, controller="zero_controller:ZeroController", single_process=True)
    assert np.all(rec.u == 0)
    np.testing.assert_allclose(rec.x[0, :, 0], -0.25, atol=1e-2)  # only noise moves the cup


def _children_running(fragment, parent=None):
    """PIDs of the processes whose parent is ``parent`` (default: this one) and whose command
    line contains ``fragment``."""
    parent = str(os.getpid() if parent is None else parent)
    for proc in Path("/proc").iterdir():
        try:
            if (proc / "stat").read_text().rsplit(")", 1)[1].split()[1] == parent and \
                    fragment in (proc / "cmdline").read_text():
                yield int(proc.name)
        except (OSError, IndexError):
            continue


def test_killed_node_fails_fast_and_keeps_partial_recording(tmp_path, config):
    killed = {}

    def progress(k, n):
        if k >= 40 and not killed:
            for pid in _children_running("SensorNode"):
                os.kill(pid, signal.SIGKILL)
                killed["t"] = time.monotonic()

    with pytest.raises(GraphError, match="'sensor' was killed by signal 9") as err:
        run_graph(tmp_path / "bag", "full", 3, 2, 0, progress=progress)
    assert time.monotonic() - killed["t"] < 2.0
    rec = read_recording(err.value.bag_dir)
    assert not rec.complete and 40 <= rec.x.shape[1] < 201
    ref = simulate(Scenario(config, "full", 3), runs=2, seed=0)
    np.testing.assert_array_equal(rec.x, ref.x[:, :rec.x.shape[1]])  # what is there is right


@pytest.fixture
def ros_context():
    """An rclpy context on a ROS domain of its own (loopback discovery: conftest)."""
    import rclpy

    from cupball_bringup.launch import DomainLease

    # The lease is held until this process exits: rclpy.shutdown leaves the context's DDS
    # participant (and its endpoints) alive, and a graph run that leased the same domain
    # afterwards saw this test's /clock publisher as a foreign one. Destroying the participant
    # is what can livelock (README, "Known upstream issues").
    lease = DomainLease()
    atexit.register(lease.release)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx, domain_id=lease.domain_id)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def _spin_until(executor, done, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return done()


def test_a_loop_node_handles_nothing_before_it_is_linked(ros_context):
    """The start-up link wait spins the executor: messages that come meanwhile are held and
    handed over, in order, once the node is linked, so no node publishes before its writers
    have matched the recorder (a plant whose link wait never ended published every state)."""
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from cupball_ros.ros_io import CLOCK_TOPIC, LOCKSTEP_QOS, LoopNode

    node = LoopNode("holder", context=ros_context)
    got = []
    node.create_subscription(Clock, CLOCK_TOPIC, lambda m: got.append(m.clock.sec), LOCKSTEP_QOS)
    talker = rclpy.create_node("talker", context=ros_context)
    pub = talker.create_publisher(Clock, CLOCK_TOPIC, LOCKSTEP_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(talker)
    assert _spin_until(executor, lambda: pub.get_subscription_count() == 1)
    for sec in (1, 2, 3):
        pub.publish(Clock(clock=Time(sec=sec)))
    assert _spin_until(executor, lambda: len(node._held) == 3)
    assert got == [] and not node.linked
    node.mark_linked()
    assert got == [1, 2, 3]
    pub.publish(Clock(clock=Time(sec=4)))
    assert _spin_until(executor, lambda: len(got) == 4) and got == [1, 2, 3, 4]


def test_the_clock_sends_step_0_only_once_the_recorder_is_ready(ros_context):
    """The recorder, the last process up, can find a writer's participant seconds after the
    writer found it; the clock driver therefore waits for the recorder's word that each of its
    subscriptions has matched its writer (/cupball/recorder/ready) before it sends step 0."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Empty

    from cupball_bringup.clock_node import ClockNode
    from cupball_core.topics import READY_TOPIC
    from cupball_ros.ros_io import CLOCK_TOPIC, LOCKSTEP_QOS

    clock = ClockNode(context=ros_context)
    peer = rclpy.create_node("peer", context=ros_context)
    steps = []
    peer.create_subscription(Clock, CLOCK_TOPIC, lambda m: steps.append(m.clock.sec), LOCKSTEP_QOS)
    ready = peer.create_publisher(Empty, READY_TOPIC, LOCKSTEP_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(clock)
    executor.add_node(peer)
    assert _spin_until(executor, lambda: clock.pub.get_subscription_count() == 1
                       and ready.get_subscription_count() == 1)
    clock.mark_linked()
    clock.start()
    _spin_until(executor, lambda: bool(steps), timeout_s=1.0)
    assert steps == [] and clock.k == -1          # linked and started, but no word yet
    ready.publish(Empty())
    assert _spin_until(executor, lambda: bool(steps)) and steps == [0] and clock.k == 0


def test_parallel_runs_do_not_disturb_each_other(tmp_path, config):
    results, errors = {}, []

    def one(seed):
        try:
            results[seed] = read_recording(run_graph(tmp_path / f"s{seed}", "full", 4, 2, seed).bag_dir)
        except Exception as exc:  # surfaced below
            errors.append(exc)

    threads = [threading.Thread(target=one, args=(s,)) for s in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for seed, rec in results.items():
        np.testing.assert_array_equal(rec.x, simulate(Scenario(config, "full", 4), 2, seed).x)


def test_existing_output_is_never_overwritten(tmp_path):
    out = tmp_path / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("data")
    with pytest.raises(FileExistsError, match="not empty"):
        run_graph(out, runs=1)
    assert (out / "keep.txt").read_text() == "data"
    with pytest.raises(ValueError, match="controller = 'nope'"):
        run_graph(tmp_path / "b2", controller="nope")


def test_truncated_recording_reads_what_is_there(recorded, tmp_path):
    src = next(Path(recorded["single"]).glob("*.mcap")).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src[: len(src) // 2])
    rec = read_recording(cut)
    assert not rec.complete and 10 < rec.x.shape[1] < 187


def test_step_timeout_names_the_silent_node(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parent) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.monotonic()
    with pytest.raises(GraphError, match=r"step 5 .* no answer from controller") as err:
        run_graph(tmp_path / "bag", "full", 4, 1, 0, controller="zero_controller:MuteController",
                  step_timeout_s=1.0)
    assert time.monotonic() - t0 < 15
    rec = read_recording(err.value.bag_dir)
    assert not rec.complete and rec.u.shape[1] == 5     # the 5 commands that were sent are kept
    logs = Path(re.search(r"node logs in (\S+)", str(err.value)).group(1))
    said = (logs / "recorder.log").read_text()          # the recorder says what is missing
    assert re.search(rf"error: recording incomplete, messages received/expected: .*{COMMAND_TOPIC} 5/186", said), said


def _stale_segments(shm=Path("/dev/shm")):
    """Fast DDS segments whose owner has gone (their lock file can be taken)."""
    import fcntl

    stale = []
    for lock in shm.glob("fastrtps_" + "?" * 16 + "_el"):
        try:
            with open(lock, "rb") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            stale.append(lock.name)
        except OSError:
            continue
    return stale


def test_a_run_leaves_no_shared_memory_segments(tmp_path):
    """Node processes exit without destroying their DDS participants (node_main._leave); the
    launcher then removes the segments they leave in /dev/shm, and those of killed nodes."""
    run_graph(tmp_path / "bag", "full", 4, 1, 0)
    assert _stale_segments() == []


def test_nodes_do_not_outlive_a_killed_launcher(tmp_path, monkeypatch):
    """SIGKILL the process that called run_graph in the middle of a run: its node processes get
    SIGTERM from the kernel (PR_SET_PDEATHSIG) and exit instead of waiting forever."""
    import subprocess
    import sys

    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parent) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = ("import sys; from cupball_bringup.launch import run_graph; "
            "run_graph(sys.argv[1], 'full', 4, 1, 0, controller='zero_controller:MuteController', "
            "step_timeout_s=60.0)")
    launcher = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "bag")])
    try:
        deadline = time.monotonic() + 30
        nodes = []
        while len(nodes) < 6 and time.monotonic() < deadline:  # wait for all six node processes
            time.sleep(0.2)
            nodes = list(_children_running("cupball_ros.host", parent=launcher.pid))
        assert len(nodes) == 6, nodes
        time.sleep(2.0)  # let the run start and stall at the silent controller
        launcher.kill()
        launcher.wait()
        deadline = time.monotonic() + 10  # generous: the nodes react within a spin period (0.2 s)
        while any(_alive(pid) for pid in nodes) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in nodes if _alive(pid)]
    finally:
        if launcher.poll() is None:
            launcher.kill()


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_stale_segment_rule(tmp_path):
    """A segment goes when its lock file can be locked and is older than min_age_s; a locked
    (live) one and a young one stay; ports stay whatever their lock says (removing dead ones under
    live senders broke later runs: cupball_ros.shm)."""
    import fcntl

    from cupball_ros.shm import remove_stale_segments

    names = {"live": "fastrtps_0123456789abcdef", "dead": "fastrtps_fedcba9876543210",
             "young": "fastrtps_00000000ffffffff"}
    port = ["fastrtps_port7413", "fastrtps_port7413_el", "sem.fastrtps_port7413_mutex"]
    for name in names.values():
        (tmp_path / name).write_bytes(b"\0" * 64)
        (tmp_path / f"{name}_el").touch()
    for name in port:
        (tmp_path / name).touch()
    old = time.time() - 60
    for f in [f"{names['live']}_el", f"{names['dead']}_el", *port]:
        os.utime(tmp_path / f, (old, old))
    with open(tmp_path / f"{names['live']}_el", "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX)           # the owner is alive
        assert remove_stale_segments(tmp_path, min_age_s=10.0) == 1
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([names["live"], f"{names['live']}_el", names["young"], f"{names['young']}_el", *port])


def test_nodes_and_joining_tools_share_the_middleware_settings(monkeypatch):
    """The launcher's node environment and ``join_domain`` (the echo's) carry the same
    settings: the domain, loopback discovery, the cupball Fast DDS profile."""
    import xml.etree.ElementTree as ET

    from cupball_bringup.launch import ros_environment
    from cupball_ros import dds

    env = ros_environment(7)
    assert {k: env[k] for k in dds.domain_environment(7)} == dds.domain_environment(7)
    assert dds.domain_environment(7)["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds.PROFILE)
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    participant = ET.parse(dds.PROFILE).getroot().find("f:participant", ns)
    assert participant.get("is_default_profile") == "true"
    for name in dds.domain_environment(9):
        monkeypatch.setenv(name, "unset")          # restored after the test
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
    dds.join_domain(9)
    assert {k: os.environ[k] for k in dds.domain_environment(9)} == dds.domain_environment(9)
    assert "ROS_LOCALHOST_ONLY" not in os.environ


@pytest.mark.parametrize("layout", ["multi", "single"])
def test_new_plant_and_controller_run_through_graph_equal_to_batch(tmp_path, config, layout):
    """A registry plant (nonlinear) and controller (input shaping) with their own parameters
    run through both paths with the same numbers (the architecture's promise)."""
    params = {"input_shaping.variant": "no_impedance", "nonlinear.lock": True}
    res = run_graph(tmp_path / "bag", "full", 3, 2, 3, config, controller="input_shaping",
                    single_process=(layout == "single"), parameters=params, plant="nonlinear")
    rec = read_recording(res.bag_dir)
    ref = simulate(Scenario(config, "full", 3, "nonlinear"), 2, 3, "input_shaping", params)
    assert rec.complete and rec.run_info["plant"] == "nonlinear" and rec.run_info["controller"] == "input_shaping"
    for key in ("x", "y", "xhat", "u"):
        np.testing.assert_array_equal(getattr(rec, key), getattr(ref, key), err_msg=key)
    assert np.max(np.abs(ref.x[:, :, 2])) > 1e-3  # the ball swings: a real run, not a trivial one
