"""pytest fixture for integration tests against a running cupball graph.

In your ``conftest.py``: ``pytest_plugins = ["cupball_bringup.testing"]``; then::

    def test_my_controller(cupball_graph):
        rec = cupball_graph(controller="my_pkg.my_node:MyController", runs=2)
        assert rec.complete and rec.x.shape == (2, 201, 7)

``cupball_graph(**kwargs)`` runs ``launch.run_graph`` (same keyword arguments) into a fresh
folder of pytest's ``tmp_path_factory`` (one per call, kept with pytest's usual retention),
on its own ROS domain with localhost discovery, and returns the ``Recording`` it wrote
(``allow_partial=False``: an incomplete run is an error). ``out=`` overrides the folder.
A subscriber of your own that watches the run from the test process (in a thread: the call
blocks until the run ends) gets the run's middleware settings (``cupball_ros.dds.MIDDLEWARE``,
set by the fixture) and joins with ``rclpy.init(domain_id=N)``, N being what the
``announce=`` callback is called with.
"""
from __future__ import annotations

import itertools

import pytest

from .launch import run_graph
from cupball_core.recording import read_recording
from cupball_ros.dds import MIDDLEWARE


@pytest.fixture
def cupball_graph(tmp_path_factory, monkeypatch):
    for name, value in MIDDLEWARE.items():       # discovery on loopback, the run's profile
        monkeypatch.setenv(name, value)
    counter = itertools.count()

    def run(**kwargs):
        out = kwargs.pop("out", None)
        if out is None:
            out = tmp_path_factory.mktemp(f"cupball_graph_{next(counter)}") / "bag"
        result = run_graph(out, **kwargs)
        return read_recording(result.bag_dir, allow_partial=False)

    return run
