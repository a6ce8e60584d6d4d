"""Topic names and message layout of the cupball graph (no ROS import: the recording reader
uses them too).

Every loop topic is ``sensor_msgs/JointState``, one message per topic per step:

- ``header.stamp`` is the simulation time k*dt of step k;
- ``name`` has one entry per value of ``position``, as JointState requires
  (``len(name) == len(position)``). A batch of R > 1 runs is laid out run-major with the
  run in the name: ``run0/x, run0/xdot, ..., run0/F, run1/x, ..., run9/F``; a batch of one
  run is a plain JointState (``x, xdot, ..., F``);
- ``velocity`` and ``effort`` are empty.

``batch_names`` builds the names, ``split_batch`` is the one decoder (nodes and the recording
reader both use it): it returns the plain state names and the values as a (runs, n) array.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np


NAMESPACE = "/cupball"
CLOCK_TOPIC = "/clock"
STATE_TOPIC = f"{NAMESPACE}/plant/state"
OBSERVATION_TOPIC = f"{NAMESPACE}/sensor/observation"
ESTIMATE_TOPIC = f"{NAMESPACE}/estimator/estimate"
COMMAND_TOPIC = f"{NAMESPACE}/controller/command"
LOOP_TOPICS = (STATE_TOPIC, OBSERVATION_TOPIC, ESTIMATE_TOPIC, COMMAND_TOPIC)
#: Published once (latched, ``std_msgs/msg/Empty``) by the recorder when each of its
#: subscriptions has matched its writer; the clock driver sends step 0 only after it.
READY_TOPIC = f"{NAMESPACE}/recorder/ready"
#: Written by the recorder into the recording only (nobody publishes it): the run information
#: as JSON in a ``std_msgs/msg/String``, at the start and again at the end. Being a topic, it
#: survives conversions (rosbags-convert, ros2 bag convert) that drop metadata records.
RUN_INFO_TOPIC = f"{NAMESPACE}/run_info"
RUN_INFO_TYPE = "std_msgs/msg/String"


@lru_cache(maxsize=64)
def _batch_names(names: tuple[str, ...], runs: int) -> tuple[str, ...]:
    if runs == 1:
        return names
    return tuple(f"run{r}/{n}" for r in range(runs) for n in names)


def batch_names(names, runs: int) -> list[str]:
    """The ``name`` array of a message carrying ``runs`` runs of the values ``names``."""
    return list(_batch_names(tuple(names), int(runs)))


@lru_cache(maxsize=64)
def _layout(name: tuple[str, ...]) -> tuple[tuple[str, ...], int]:
    """(plain names, runs) of a ``name`` array; ValueError when it is not a batch layout."""
    if not name or not name[0].startswith("run0/"):
        return name, 1
    plain = []
    for entry in name:
        if not entry.startswith("run0/"):
            break
        plain.append(entry[len("run0/"):])
    n = len(plain)
    runs, rest = divmod(len(name), n)
    if rest or name != _batch_names(tuple(plain), runs):
        raise ValueError(f"JointState name {list(name)[:3]}...: not the run-major layout "
                         f"run<r>/<state> of {runs} runs x {plain}")
    return tuple(plain), runs


def split_batch(name, position) -> tuple[list[str], np.ndarray]:
    """(plain names, values (runs, len(names))) of a loop message's ``name`` and ``position``."""
    plain, runs = _layout(tuple(name))
    values = np.asarray(position, dtype=float)
    if values.size != len(name):
        raise ValueError(f"JointState with {len(name)} names and {values.size} positions: "
                         "expected one position per name")
    return list(plain), values.reshape(runs, len(plain))


def batch_values(position, name) -> np.ndarray:
    """(runs, n) values of a loop message (``split_batch`` without the names)."""
    return split_batch(name, position)[1]
