"""ament_python package ofc_controller: builds with colcon in a ROS install and with pip elsewhere."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ofc_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob(PACKAGE + "/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cupball developers",
    maintainer_email="cupball@example.org",
    description="Stochastic optimal feedback controller (Todorov 2005 kalman_lqg solver) and replay controller.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = ofc_controller.controller_node:main",
            "replay_controller_node = ofc_controller.replay_controller_node:main",
            "ofc_solve = ofc_controller.solve:main",
        ],
    },
)
