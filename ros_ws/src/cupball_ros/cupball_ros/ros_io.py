"""ROS plumbing shared by every cupball node: QoS, message codec, parameters, the node bases.

Message layout (every loop topic is ``sensor_msgs/JointState``, ``cupball_core.topics``):
``header.stamp`` is the simulation time k*dt of the step; ``position`` holds the runs x n
values run-major and ``name`` names each of them (``run0/x, run0/xdot, ..., run9/F``; a batch
of one run has the plain names ``x, xdot, ...``). ``encode``/``decode`` are the only codec.
"""
from __future__ import annotations

import array
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from cupball_core import registry
from cupball_core.config import PARAMETER_DOCS, Config
from cupball_core.scenario import Scenario
from cupball_core.topics import (CLOCK_TOPIC, COMMAND_TOPIC, ESTIMATE_TOPIC, LOOP_TOPICS,  # noqa: F401
                                 OBSERVATION_TOPIC, STATE_TOPIC, batch_names, batch_values)

#: Which node publishes each loop topic (to name the culprit of a stalled step).
PUBLISHER_OF = {CLOCK_TOPIC: "clock", STATE_TOPIC: "plant", OBSERVATION_TOPIC: "sensor",
                ESTIMATE_TOPIC: "estimator", COMMAND_TOPIC: "controller"}

#: The topics of a run; each has exactly one publisher, a node of the run.
RUN_TOPICS = (CLOCK_TOPIC, *LOOP_TOPICS)

#: Lockstep QoS: nothing may be lost, late-matched readers get the history (start-up).
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

RUN_PARAMETERS = {
    "run.internal_model": ("full", "internal model of estimator and controller: full | no_impedance | rigid"),
    "run.block": (3, "experimental block (one of task.blocks)"),
    "run.plant": (registry.DEFAULTS["plant"], "true plant: a name of cupball_core.registry or module:Class"),
    "run.controller": (registry.DEFAULTS["controller"], "controller: a name of cupball_core.registry or module:Class"),
    "run.runs": (10, "stochastic runs carried together in every message (batch size)"),
    "run.seed": (0, "seed of the noise streams"),
}


@dataclass(frozen=True)
class RunSpec:
    """What one graph run simulates: the scenario, controller, batch size and seed."""

    scenario: Scenario
    controller: str
    runs: int
    seed: int

    @property
    def dt_ns(self) -> int:
        return round(self.scenario.dt_s * 1e9)


def declare(node: Node, name: str, default: Any, description: str | None = None) -> Any:
    """Declare one typed, described parameter and return its value."""
    text = description if description is not None else PARAMETER_DOCS.get(name, name)
    return node.declare_parameter(name, default, ParameterDescriptor(description=text)).value


def declare_run_parameters(node: Node) -> RunSpec:
    """Declare every configuration and run parameter (typed, described) and read them back."""
    values = {name: declare(node, name, default) for name, default in Config().to_flat().items()}
    run = {name: declare(node, name, default, text) for name, (default, text) in RUN_PARAMETERS.items()}
    sc = Scenario(Config.from_flat(values), run["run.internal_model"], run["run.block"], run["run.plant"])
    return RunSpec(sc, run["run.controller"], run["run.runs"], run["run.seed"])


def build_component(node: "LoopNode", kind: str, name: str):
    """Declare a registry component's own parameters on ``node`` and construct it for the run."""
    values = {key: declare(node, key, default, text)
              for key, (default, text) in registry.parameters_of(kind, name).items()}
    s = node.spec
    return registry.build(kind, name, s.scenario, s.seed, s.runs, values)


def step_of(msg, dt_ns: int) -> int:
    """Step index k of a stamped message (stamp = k * dt)."""
    stamp = msg.header.stamp if hasattr(msg, "header") else msg.clock
    return round((stamp.sec * 1_000_000_000 + stamp.nanosec) / dt_ns)


def set_stamp(stamp, k: int, dt_ns: int) -> None:
    t = k * dt_ns
    stamp.sec, stamp.nanosec = divmod(t, 1_000_000_000)


def encode(k: int, dt_ns: int, names, values: np.ndarray) -> JointState:
    """A JointState for step k holding values (runs, len(names)), names per value
    (``cupball_core.topics``)."""
    values = np.ascontiguousarray(values, dtype=float).reshape(-1, len(names))
    msg = JointState()
    set_stamp(msg.header.stamp, k, dt_ns)
    msg.name = batch_names(names, values.shape[0])
    msg.position = array.array("d", values.tobytes())
    return msg


def decode(msg: JointState) -> np.ndarray:
    """(runs, n) values of a loop message (``cupball_core.topics.split_batch``)."""
    return batch_values(msg.position, msg.name)


#: The node whose subscription every writer of a run topic waits for at start-up.
RECORDER_NODE = "recorder"


def unlinked(node: Node, publishers=(), subscriptions=()) -> list[str]:
    """The topics of ``node`` not linked yet: a subscription that has matched no publisher; a
    publisher that has matched no subscription, or, on a run topic, fewer than the ROS graph
    shows for the node's namespace or none of the run's recorder (a writer sends only to
    readers it has matched, and the recorder is not in the lockstep: found late on a loaded
    machine it missed a whole topic)."""
    ns, missing = node.get_namespace(), []
    for pub in publishers:
        matched = pub.get_subscription_count()
        if pub.topic_name in RUN_TOPICS:
            subs = [i for i in node.get_subscriptions_info_by_topic(pub.topic_name) if i.node_namespace == ns]
            if matched < max(1, len(subs)) or not any(i.node_name == RECORDER_NODE for i in subs):
                missing.append(pub.topic_name)
        elif matched < 1:
            missing.append(pub.topic_name)
    missing += [s.topic_name for s in subscriptions if s.get_publisher_count() < 1]
    return missing


def wait_for_links(node: Node, executor, publishers=(), subscriptions=(), timeout_s: float = 10.0,
                   should_stop=lambda: False) -> None:
    """Wait until every endpoint is linked (``unlinked``).

    Raises TimeoutError naming the unlinked topics, InterruptedError once ``should_stop()``.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        if should_stop():
            raise InterruptedError(f"{node.get_name()}: stopped while waiting for peers")
        missing = unlinked(node, publishers, subscriptions)
        if not missing:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"{node.get_name()}: no peer on {sorted(set(missing))} after {timeout_s} s "
                               f"(writers of run topics wait for the run's {RECORDER_NODE})")
        executor.spin_once(timeout_sec=0.02)


def make_executor(context, events: bool = True):
    """EventsExecutor (fast, experimental), or SingleThreadedExecutor (wait sets) when
    ``events`` is False or the EventsExecutor is unavailable."""
    if not events:
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    except Exception:  # pragma: no cover - depends on the rclpy build
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)


class LoopNode(Node):
    """Base of the loop nodes: declares the run parameters, tracks when its duty is done, and
    admits only its run's publishers.

    Every subscription to a run topic (``RUN_TOPICS``) counts the publishers it has matched
    (the DDS ``matched`` event, total count since creation). Each run topic has exactly one
    publisher, a node of the run; a second one (an orphan of an earlier run on this domain, a
    user's ``ros2 topic pub``) sets ``error`` naming it, and the host ends the run: a message
    from it may already have been taken, so the run fails rather than mix silently. The check
    costs nothing per message.

    Messages that arrive before the host has found every peer of the node (``linked``, set
    after ``wait_for_links``) are held and handed to their callbacks, in order, once it has:
    the link wait spins the executor, and a node that reacted to them would publish before its
    writers had matched the recorder (README, "Known upstream issues").
    """

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.listener = None  # called whenever done or error changes (set by the host)
        self._done, self._error = False, None
        self._linked, self._held = False, []  # messages taken before the node was linked
        self.spec = declare_run_parameters(self)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """``Node.create_subscription``; on a run topic it also refuses foreign publishers.
        Messages taken before the node is ``linked`` are held until it is."""
        if topic in RUN_TOPICS and "event_callbacks" not in kwargs:
            kwargs["event_callbacks"] = SubscriptionEventCallbacks(matched=self._on_matched(topic))
            checked = callback

            def callback(msg) -> None:  # nothing more is taken once the run has failed
                if not self._error:
                    checked(msg)
        inner = callback

        def held(msg) -> None:
            if self._linked:
                inner(msg)
            else:
                self._held.append((inner, msg))
        return super().create_subscription(msg_type, topic, held, qos_profile, **kwargs)

    @property
    def linked(self) -> bool:
        """True once the host has found every peer of this node (``link_endpoints``)."""
        return self._linked

    def mark_linked(self) -> None:
        """Called by the host once ``wait_for_links`` has returned: hand the held messages to
        their callbacks, in the order they came, and every later one at once."""
        self._linked = True
        held, self._held = self._held, []
        for callback, msg in held:
            callback(msg)

    def _on_matched(self, topic: str):
        def callback(info) -> None:
            if info.total_count > 1 and not self.error:
                self.error = self._name_foreign(topic, info.total_count)
        return callback

    def _name_foreign(self, topic: str, matched: int, wait_s: float = 2.0) -> str:
        """The error naming the foreign publisher. Its node name reaches the ROS graph (updated
        by rmw's own thread) a little after its endpoint: wait up to ``wait_s`` for it (0.5 s
        was once too short in a full test suite); the node takes no message meanwhile, and the
        run stops anyway."""
        deadline = time.monotonic() + wait_s
        text, named = foreign_publishers(self, topic, matched)
        while not named and time.monotonic() < deadline:
            time.sleep(0.02)
            text, named = foreign_publishers(self, topic, matched)
        return text

    def status(self) -> list[str]:
        """Words of this node's heartbeat line (``name=value``)."""
        return []

    @property
    def done(self) -> bool:
        """True once this node has done its part of every step."""
        return self._done

    @done.setter
    def done(self, value: bool) -> None:
        self._done = value
        if value and self.listener:
            self.listener()

    @property
    def error(self) -> str | None:
        """Why this node cannot go on (the run then fails), or None."""
        return self._error

    @error.setter
    def error(self, value: str | None) -> None:
        self._error = value
        if value and self.listener:
            self.listener()

    @property
    def n_steps(self) -> int:
        return self.spec.scenario.n_steps

    def link_endpoints(self):
        """(publishers, subscriptions) that must be matched before the run starts."""
        return [], []

    def run_subscriptions(self, topic: str) -> int:
        """How many subscriptions of this run (this node's namespace) the ROS graph shows on ``topic``."""
        ns = self.get_namespace()
        return sum(1 for i in self.get_subscriptions_info_by_topic(topic) if i.node_namespace == ns)

    def flush(self, timeout_s: float = 5.0, beat=None) -> None:
        """Block until every subscriber of this run has matched each publisher and acknowledged
        what it published (at most ``timeout_s`` per publisher), calling ``beat()`` every 0.1 s.

        Matched first: a writer sends only to the readers it has matched, so acknowledgements
        alone can be complete while a reader the graph already shows (the recorder, found late
        on a loaded machine) has received nothing; once it matches, the transient-local history
        reaches it. Measured: a run whose recorder got 0 of 187 plant states, all else complete.
        """
        from rclpy.duration import Duration

        for pub in self.publishers:
            deadline = time.monotonic() + timeout_s
            while True:
                if pub.get_subscription_count() >= self.run_subscriptions(pub.topic_name):
                    if pub.wait_for_all_acked(Duration(seconds=0.1)):
                        break
                else:
                    time.sleep(0.02)
                if time.monotonic() >= deadline:
                    print(f"warning: node {self.get_name()}: {pub.topic_name}: {pub.get_subscription_count()} of "
                          f"{self.run_subscriptions(pub.topic_name)} subscribers matched, not every one acknowledged "
                          f"the last messages within {timeout_s:g} s; they may be lost", file=sys.stderr, flush=True)
                    break
                if beat:
                    beat()


UNKNOWN_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"


def foreign_publishers(node: Node, topic: str, matched: int) -> tuple[str, bool]:
    """The error of a run topic with more than one publisher, naming those of other runs, and
    whether every one of them could be named."""
    ns = node.get_namespace()
    others = [i for i in node.get_publishers_info_by_topic(topic) if i.node_namespace != ns]
    names = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in others]
    named = bool(others) and all(i.node_namespace != UNKNOWN_NAMESPACE for i in others)
    return (f"a publisher that is not of this run (namespace {ns}) sent on {topic}: "
            f"{', '.join(names) or 'gone already'}; {matched} publishers matched, expected 1; "
            "its messages are refused and the run stops"), named


class ClockedNode(LoopNode):
    """A loop node that publishes step k once /clock has reached k (``clock_k``) and buffers
    its inputs by step; ``advance()`` runs after every clock tick and every buffered input."""

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.clock_k = -1    # latest step the clock allows
        self.sub_clock = self.create_subscription(Clock, CLOCK_TOPIC, self.on_clock, LOCKSTEP_QOS)

    def on_clock(self, msg: Clock) -> None:
        self.clock_k = max(self.clock_k, step_of(msg, self.spec.dt_ns))
        self.advance()

    def buffer_into(self, store: dict):
        """Subscription callback keeping the first message of each step in ``store``."""
        def callback(msg: JointState) -> None:
            store.setdefault(step_of(msg, self.spec.dt_ns), msg)
            self.advance()
        return callback

    def advance(self) -> None:
        raise NotImplementedError

