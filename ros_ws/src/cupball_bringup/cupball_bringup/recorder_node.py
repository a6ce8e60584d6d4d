"""Recorder: writes every loop topic and /clock, as received (serialized CDR), into MCAP.

The run information (configuration, run settings, the components' own parameters such as
``pd.kp``, software version) goes into the recording's metadata (``cupball_core.recording``).

Finishes when every topic has its N+1 (commands: N) messages; on shutdown before that (a
node died, the run was stopped) it closes the file as an incomplete but readable recording,
and says which topics are short. More distinct steps on a topic than the run has fails the run
at once, naming the topic (they cannot be this run's).
Its heartbeat lines (``cupball_ros.host``) carry ``recorder.messages`` (written),
``recorder.repeats`` (a step received again; written once) and ``recorder.reordered`` (a
step older than the newest already received on its topic); the last line, ``recorder ...``,
gives the final counts.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from cupball_core import __version__ as VERSION
from cupball_core.recording import RecordingWriter, stamp_ns
from cupball_core.topics import CLOCK_TOPIC, COMMAND_TOPIC, LOOP_TOPICS, READY_TOPIC
from cupball_ros.host import main_for, say
from cupball_ros.ros_io import LOCKSTEP_QOS, LoopNode, declare

from .parameters import component_parameters

TOPIC_TYPES = {CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
               **{t: "sensor_msgs/msg/JointState" for t in LOOP_TOPICS}}


def excess(topic: str, count: int, expected: int) -> str | None:
    """The run's error when a topic has more distinct steps than the run has (a run's steps are
    written once each, so the extra ones are not of this run), else None."""
    if count > expected:
        return (f"recorder: {count} distinct steps on {topic}, the run has {expected}: messages that "
                "are not of this run (a node of another run on this ROS domain?)")
    return None


class RecorderNode(LoopNode):
    #: Hosted alone, the recorder spins a wait set, not the EventsExecutor: under it, now and
    #: then one subscription never delivered a message although its reader had them all (0 of
    #: 187 plant states; README, "Known upstream issues"). A wait set takes whatever is queued.
    #: It costs about 25 % of the multi-process lockstep rate (docs/benchmarks.md).
    WAIT_SET = True

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        out = declare(self, "recorder.output", "", "bag directory to create")
        if not out:
            raise ValueError("recorder.output is empty: give the bag directory to write")
        s = self.spec
        # The components' own parameters as the run's nodes see them (declared here too).
        own = {name: declare(self, name, default, text) for name, (default, text)
               in component_parameters(s.controller, s.scenario.plant).items()}
        run_info = {"software_version": VERSION, "internal_model": s.scenario.internal_model,
                    "block": s.scenario.block, "plant": s.scenario.plant, "runs": s.runs, "seed": s.seed,
                    "controller": s.controller,
                    "n_steps": self.n_steps, "dt_s": s.scenario.dt_s,
                    "parameters": json.loads(json.dumps(s.scenario.config.to_flat())),
                    "component_parameters": json.loads(json.dumps(own))}
        self.writer = RecordingWriter(Path(out), TOPIC_TYPES, run_info)
        self.stamps = {t: set() for t in TOPIC_TYPES}
        self.expected = {t: self.n_steps + (0 if t == COMMAND_TOPIC else 1) for t in TOPIC_TYPES}
        self.repeats = self.reordered = 0
        self.newest = {t: -1 for t in TOPIC_TYPES}  # newest stamp received per topic, ns
        self.subs = [self.create_subscription(Clock if t == CLOCK_TOPIC else JointState, t,
                                              self._on(t), LOCKSTEP_QOS, raw=True) for t in TOPIC_TYPES]
        self.pub_ready = self.create_publisher(Empty, READY_TOPIC, LOCKSTEP_QOS)

    def link_endpoints(self):
        return [], self.subs

    def start(self) -> None:
        """Every subscription has matched its writer (the host's link wait): tell the clock
        driver, which sends step 0 only then. A writer's own link wait sees only its side of
        the match; the recorder, the last process up, can discover a writer's participant
        0.2-1.7 s after that writer discovered it (measured on a loaded 2-core machine), and
        whatever that writer sent meanwhile reaches the recorder only once it has matched."""
        self.pub_ready.publish(Empty())

    def _on(self, topic: str):
        def callback(data: bytes) -> None:
            t = stamp_ns(data)
            seen = self.stamps[topic]
            if t in seen:  # a repeat (re-delivery) is written once
                self.repeats += 1
            else:
                self.reordered += t < self.newest[topic]
                self.newest[topic] = max(self.newest[topic], t)
                seen.add(t)
                self.writer.write(topic, data, t)
                self.error = self.error or excess(topic, self.writer.counts[topic], self.expected[topic])
            self.done = self.writer.counts == self.expected
        return callback

    def status(self) -> list[str]:
        return [f"recorder.messages={sum(self.writer.counts.values())}",
                f"recorder.repeats={self.repeats}", f"recorder.reordered={self.reordered}"]

    def close(self) -> None:
        self.writer.close(complete=self.done)
        say(" ".join(["recorder", *self.status()]))
        short = [f"{t} {self.writer.counts[t]}/{n}" for t, n in self.expected.items()
                 if self.writer.counts[t] < n]
        if short:
            print(f"error: recording incomplete, messages received/expected: {', '.join(short)}",
                  file=sys.stderr, flush=True)


def main(args=None) -> int:
    return main_for(RecorderNode, args)
