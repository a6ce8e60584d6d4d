"""Test-wide set-up: ROS network rule, a private gain cache, the default configuration."""
import os

import pytest

from cupball_ros.dds import MIDDLEWARE

# Network rule: every test that may start nodes keeps DDS discovery on loopback; participants
# created in this process get the run's Fast DDS profile too (cupball_ros.dds).
os.environ.update(MIDDLEWARE)


@pytest.fixture(autouse=True, scope="session")
def _private_gain_cache(tmp_path_factory):
    os.environ["CUPBALL_CACHE_DIR"] = str(tmp_path_factory.mktemp("gain_cache"))
    os.environ.setdefault("ROS_LOG_DIR", str(tmp_path_factory.mktemp("ros_log")))


@pytest.fixture(scope="session")
def config():
    from cupball_core.config import load_config

    return load_config()


pytest_plugins = ["cupball_bringup.testing"]
