"""Clock driver: advances /clock by one step only when every loop node has handled the step.

Step k is handled when the driver has seen the state, observation and estimate of step k and
(for k < N) the command of step k. Step 0 goes out only once the recorder has said that each of
its subscriptions has matched its writer (``READY_TOPIC``). A step that does not complete within
``lockstep.step_timeout_s`` (step 0: plus the nodes' start-up link timeout) ends the run with an
error naming the nodes that did not answer. Progress goes to stdout as ``progress K/N`` lines.
"""
from __future__ import annotations

import time

from rclpy.clock import Clock as WallClock
from rclpy.clock import ClockType
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from cupball_core.recording import stamp_ns
from cupball_core.topics import CLOCK_TOPIC, COMMAND_TOPIC, LOOP_TOPICS, READY_TOPIC
from cupball_ros.host import LINK_TIMEOUT_S, main_for, say
from cupball_ros.ros_io import LOCKSTEP_QOS, PUBLISHER_OF, LoopNode, declare, set_stamp


class ClockNode(LoopNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("clock", **kwargs)
        self.step_timeout_s = declare(self, "lockstep.step_timeout_s", 5.0,
                                      "seconds a step may take before the run fails")
        self.k = -1
        self.seen = {t: set() for t in LOOP_TOPICS}
        self.pub = self.create_publisher(Clock, CLOCK_TOPIC, LOCKSTEP_QOS)
        self.subs = [self.create_subscription(JointState, t, self._on(t), LOCKSTEP_QOS, raw=True)
                     for t in LOOP_TOPICS]
        self.started = self.recorder_ready = False
        self.sub_ready = self.create_subscription(Empty, READY_TOPIC, self._on_ready, LOCKSTEP_QOS)
        self.last_progress = time.monotonic()
        self.watchdog = self.create_timer(0.1, self.check_stall,
                                          clock=WallClock(clock_type=ClockType.STEADY_TIME))
        self._report_every = max(1, self.n_steps // 10)

    def link_endpoints(self):
        return [self.pub], self.subs

    def start(self) -> None:
        self.started = True
        self.advance()

    def _on_ready(self, msg: Empty) -> None:
        self.recorder_ready = True
        if self.started:
            self.advance()

    def _on(self, topic: str):
        def callback(data: bytes) -> None:
            self.seen[topic].add(stamp_ns(data) // self.spec.dt_ns)
            if self.complete(self.k):
                self.advance()
        return callback

    def pending(self, k: int) -> list[str]:
        topics = [t for t in LOOP_TOPICS if not (t == COMMAND_TOPIC and k == self.n_steps)]
        return [t for t in topics if k not in self.seen[t]]

    def complete(self, k: int) -> bool:
        return k >= 0 and not self.pending(k)

    def advance(self) -> None:
        if not (self.started and self.recorder_ready):
            return
        while self.k < 0 or (self.complete(self.k) and not self.done):
            if self.k == self.n_steps:
                self.done = True
                say(f"progress {self.k}/{self.n_steps}")
                say(f"lockstep_seconds {time.perf_counter() - self.t_start:.6f}")
                return
            self.k += 1
            if self.k == 0:
                self.t_start = time.perf_counter()
            msg = Clock()
            set_stamp(msg.clock, self.k, self.spec.dt_ns)
            self.pub.publish(msg)
            self.last_progress = time.monotonic()
            if self.k % self._report_every == 0:
                say(f"progress {self.k}/{self.n_steps}")

    def check_stall(self) -> None:
        if self.done or self.error:
            return
        # Step 0 also waits for the other nodes to find their peers, which they give up on (and
        # report) after LINK_TIMEOUT_S: slow discovery on a loaded machine is not a silent node.
        limit = self.step_timeout_s + (LINK_TIMEOUT_S if self.k <= 0 else 0.0)
        if time.monotonic() - self.last_progress > limit:
            if not self.recorder_ready:
                self.error = (f"step 0 not sent within {limit} s: the recorder did not report each of its "
                              "subscriptions matched with its writer")
                return
            late = sorted({PUBLISHER_OF[t] for t in self.pending(self.k)})
            self.error = (f"step {self.k} (t = {self.k * self.spec.scenario.dt_s:.2f} s) did not complete "
                          f"within {limit} s: no answer from {', '.join(late)}")


def main(args=None) -> int:
    return main_for(ClockNode, args)
