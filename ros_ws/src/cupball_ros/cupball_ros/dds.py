"""The middleware settings of every process on a cupball run's ROS domain: the run's nodes
and whatever joins them (``cupball_bringup.echo``, a test's or a user's own subscriber).

A process that joins without the run's Fast DDS profile can miss the run altogether and hold
it up: measured with ``cupball_bringup.echo`` started 1.5 s before a 2-run graph under pytest,
8 of 19 runs, the echo learned of at most 3 of the run's 6 nodes, lost them again when their
20 s lease ran out and received nothing, while the run took 39 s instead of 5 until the echo
gave up; with the profile 12 of 12 passed, and 30 of 30 in a later series (README, "Known
upstream issues"). The variables are read when rclpy initialises, and the profile file once
per process, when its first participant is created: set them before.
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: The Fast DDS profile of cupball processes: quick discovery announcements, 50 ms writer
#: heartbeats (README, "Known upstream issues").
PROFILE = Path(__file__).with_name("fastdds_profile.xml")


#: Every cupball process's middleware: discovery on this machine only (the network rule),
#: Fast DDS with the cupball profile.
MIDDLEWARE = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE),
              "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}


def domain_environment(domain_id: int) -> dict[str, str]:
    """The environment variables of a process on ROS domain ``domain_id``: the domain and
    ``MIDDLEWARE``."""
    return {"ROS_DOMAIN_ID": str(domain_id), **MIDDLEWARE}


def apply_domain(env: MutableMapping[str, str], domain_id: int) -> None:
    """Set ``env`` (an environment) for ROS domain ``domain_id``: ``domain_environment``, and
    no ``ROS_LOCALHOST_ONLY`` (deprecated; it would override the discovery range)."""
    env.update(domain_environment(domain_id))
    env.pop("ROS_LOCALHOST_ONLY", None)


def join_domain(domain_id: int) -> None:
    """Set this process's environment for ROS domain ``domain_id`` (``apply_domain``); call it
    before the process's first ``rclpy.init``."""
    apply_domain(os.environ, domain_id)
