"""OFC controller node: u[k] = -L[k] xhat[k] from the estimate, published as the command.

Contract of every cupball controller (see README): subscribe /cupball/estimator/estimate,
publish exactly one /cupball/controller/command per estimate of steps 0..N-1, with the
estimate's stamp, name ["u"] and runs values in position; ignore repeats.
"""
from __future__ import annotations

from cupball_plant.node_main import main_for
from cupball_plant.ros_io import COMMAND_TOPIC, ESTIMATE_TOPIC, LOCKSTEP_QOS, LoopNode, decode, encode, step_of
from sensor_msgs.msg import JointState

from .policy import FeedbackPolicy
from .problem import solve_scenario


class ControllerNode(LoopNode):
    """Base of controllers: the lockstep duty; subclasses implement ``command(k, xhat)``."""

    def __init__(self, name: str = "controller", **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.k = 0
        self.pub = self.create_publisher(JointState, COMMAND_TOPIC, LOCKSTEP_QOS)
        self.sub = self.create_subscription(JointState, ESTIMATE_TOPIC, self.on_estimate, LOCKSTEP_QOS)

    def link_endpoints(self):
        return [self.pub], [self.sub]

    def on_estimate(self, msg: JointState) -> None:
        if step_of(msg, self.spec.dt_ns) != self.k or self.k >= self.n_steps:
            return
        u = self.command(self.k, decode(msg))
        self.pub.publish(encode(self.k, self.spec.dt_ns, ["u"], u))
        self.k += 1
        self.done = self.k == self.n_steps

    def command(self, k: int, xhat):  # pragma: no cover - abstract
        raise NotImplementedError


class OFCControllerNode(ControllerNode):
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        sc = self.spec.scenario
        self.policy = FeedbackPolicy(solve_scenario(sc).L, sc.internal.n)

    def command(self, k: int, xhat):
        return self.policy.command(k, xhat)   # the numerics: u = -L[k] xhat


def main(args=None) -> int:
    return main_for(OFCControllerNode, args)
