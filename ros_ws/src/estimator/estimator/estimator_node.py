"""Estimator node: Kalman filter of the chosen internal model (delay-augmented).

Publishes the present-state estimate xhat[k] (internal-model states) on
/cupball/estimator/estimate once /clock has reached k*dt; with the observation y[k] and the
efference copy u[k] (/cupball/controller/command) it computes xhat[k+1].
"""
from __future__ import annotations

from cupball_plant.node_main import main_for
from cupball_plant.ros_io import (CLOCK_TOPIC, COMMAND_TOPIC, ESTIMATE_TOPIC, LOCKSTEP_QOS,
                                  OBSERVATION_TOPIC, LoopNode, decode, encode, step_of)
from ofc_controller.problem import scenario_problem, solve_scenario
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from .kalman import DelayKalmanFilter


class EstimatorNode(LoopNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("estimator", **kwargs)
        s = self.spec
        gains = solve_scenario(s.scenario)
        self.kf = DelayKalmanFilter(scenario_problem(s.scenario), gains.K, s.scenario, s.seed, s.runs)
        self.states = s.scenario.internal.states
        self.clock_k, self.published = -1, -1
        self.observations, self.commands = {}, {}
        self.pub = self.create_publisher(JointState, ESTIMATE_TOPIC, LOCKSTEP_QOS)
        self.sub_clock = self.create_subscription(Clock, CLOCK_TOPIC, self.on_clock, LOCKSTEP_QOS)
        self.sub_obs = self.create_subscription(JointState, OBSERVATION_TOPIC, self.on_observation, LOCKSTEP_QOS)
        self.sub_cmd = self.create_subscription(JointState, COMMAND_TOPIC, self.on_command, LOCKSTEP_QOS)

    def link_endpoints(self):
        return [self.pub], [self.sub_clock, self.sub_obs, self.sub_cmd]

    def on_clock(self, msg: Clock) -> None:
        self.clock_k = max(self.clock_k, step_of(msg, self.spec.dt_ns))
        self.advance()

    def on_observation(self, msg: JointState) -> None:
        self.observations.setdefault(step_of(msg, self.spec.dt_ns), msg)
        self.advance()

    def on_command(self, msg: JointState) -> None:
        self.commands.setdefault(step_of(msg, self.spec.dt_ns), msg)
        self.advance()

    def advance(self) -> None:
        k = self.kf.k
        if self.published < k <= self.clock_k:
            self.pub.publish(encode(k, self.spec.dt_ns, self.states, self.kf.current))
            self.published = k
            self.done = k == self.n_steps
        if self.published == k and k in self.observations and k in self.commands:
            # the numerics: xhat[k+1] = A xhat + B u + K (y - H xhat) + E0 eta
            self.kf.update(decode(self.commands.pop(k)), decode(self.observations.pop(k)))
            self.advance()


def main(args=None) -> int:
    return main_for(EstimatorNode, args)
