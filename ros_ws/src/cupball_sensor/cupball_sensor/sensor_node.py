"""Sensor node: delayed, noisy observations of the true state.

Subscribes to /cupball/plant/state and publishes y[k] = H x[k-d] + D0 v[k] on
/cupball/sensor/observation with the stamp of x[k].
"""
from __future__ import annotations

from cupball_plant.node_main import main_for
from cupball_plant.ros_io import (LOCKSTEP_QOS, OBSERVATION_TOPIC, STATE_TOPIC, LoopNode, decode,
                                  encode, step_of)
from sensor_msgs.msg import JointState

from .sensing import DelayedSensor


class SensorNode(LoopNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("sensor", **kwargs)
        s = self.spec
        self.sensor = DelayedSensor(s.scenario, s.seed, s.runs)
        self.channels = s.scenario.observed
        self.k = 0
        self.pub = self.create_publisher(JointState, OBSERVATION_TOPIC, LOCKSTEP_QOS)
        self.sub = self.create_subscription(JointState, STATE_TOPIC, self.on_state, LOCKSTEP_QOS)

    def link_endpoints(self):
        return [self.pub], [self.sub]

    def on_state(self, msg: JointState) -> None:
        if step_of(msg, self.spec.dt_ns) != self.k:
            return  # a repeat of a step already handled
        y = self.sensor.observe(decode(msg))   # the numerics: y = H x[k-d] + D0 v
        self.pub.publish(encode(self.k, self.spec.dt_ns, self.channels, y))
        self.done = self.k == self.n_steps
        self.k += 1


def main(args=None) -> int:
    return main_for(SensorNode, args)
