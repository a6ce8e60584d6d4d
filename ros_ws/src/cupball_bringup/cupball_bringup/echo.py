"""Print the messages of a topic of a running cupball graph, decoded (like ``ros2 topic echo``).

    python -m cupball_bringup.echo --domain N TOPIC [--count K]

N is the ``ROS_DOMAIN_ID`` the launcher prints when a run starts. The echo joins with the
run's own middleware settings (``cupball_ros.dds.join_domain``: discovery on this machine, the
cupball Fast DDS profile). Loop topics print the step, the stamp
and the values as runs x states with their names; ``/clock`` prints the time. The lockstep
QoS (reliable, transient local) means a late subscriber still gets the steps so far.
"""
from __future__ import annotations

import sys

import numpy as np

from cupball_core.cli import parser
from cupball_core.topics import CLOCK_TOPIC, LOOP_TOPICS, split_batch
from cupball_ros.dds import join_domain


def format_message(topic: str, msg) -> str:
    """One printed message: the decoded (runs, n) values with their names."""
    if topic == CLOCK_TOPIC:
        return f"{topic} clock {msg.clock.sec + msg.clock.nanosec * 1e-9:.3f} s"
    names, values = split_batch(msg.name, msg.position)
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    with np.printoptions(precision=5, suppress=True, linewidth=160):
        return (f"{topic} t = {t:.3f} s, {values.shape[0]} run(s) x {names}\n{values}")


def main(argv: list[str] | None = None) -> int:
    ap = parser("python -m cupball_bringup.echo", __doc__)
    ap.add_argument("topic", choices=[CLOCK_TOPIC, *LOOP_TOPICS], help="topic to print")
    ap.add_argument("--domain", type=int, required=True, help="ROS_DOMAIN_ID of the run")
    ap.add_argument("--count", type=int, default=0, help="stop after this many messages (0: until Ctrl-C)")
    args = ap.parse_args(argv)
    join_domain(args.domain)        # the run's settings, read by the middleware at init

    import rclpy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from cupball_ros.ros_io import LOCKSTEP_QOS

    rclpy.init(args=[])
    node = rclpy.create_node("cupball_echo")
    seen = [0]

    def show(msg) -> None:
        print(format_message(args.topic, msg), flush=True)
        seen[0] += 1

    node.create_subscription(Clock if args.topic == CLOCK_TOPIC else JointState, args.topic, show, LOCKSTEP_QOS)
    try:
        while rclpy.ok() and not (args.count and seen[0] >= args.count):
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
