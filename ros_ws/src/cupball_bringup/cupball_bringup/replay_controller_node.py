"""Open-loop replay controller: plays back the command sequence of an earlier recording.

The feed-forward replay of Sharif Razavian et al. (2023): u[k] is the recorded command of
step k, whatever the estimate says. It keeps the controller's lockstep duty (one command per
estimate of steps 0..N-1). Parameter ``replay.recording``: the bag directory to replay; its
batch size and number of steps must match this run's.
"""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from cupball_plant.node_main import main_for
from ofc_controller.controller_node import ControllerNode

from .recording import read_recording


class ReplayControllerNode(ControllerNode):
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        path = self.declare_parameter("replay.recording", "", ParameterDescriptor(
            description="recording (bag directory) whose commands are played back")).value
        if not path:
            raise ValueError("replay.recording is empty: give the recording to replay")
        u = read_recording(path).u
        want = (self.spec.runs, self.n_steps)
        if u.shape[:2] != want:
            raise ValueError(f"replay.recording {path}: commands of shape {u.shape[:2]} (runs, steps), "
                             f"this run needs {want}")
        self.recorded = u

    def command(self, k: int, xhat):
        return self.recorded[:, k]


def main(args=None) -> int:
    return main_for(ReplayControllerNode, args)
