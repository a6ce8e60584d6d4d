"""A user-written controller for the swap test: commands zero force (the cup stays put)."""
import numpy as np

from ofc_controller.controller_node import ControllerNode


class ZeroController(ControllerNode):
    def command(self, k, xhat):
        return np.zeros((xhat.shape[0], 1))
