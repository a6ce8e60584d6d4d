"""ament_python package cupball_bringup: builds with colcon in a ROS install and with pip elsewhere."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cupball_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["*.yaml", "*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob(PACKAGE + "/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cupball developers",
    maintainer_email="cupball@example.org",
    description="Launch scripts, clock driver, recorder and batch simulator of the cupball graph.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "cupball_run = cupball_bringup.run:main",
            "clock_node = cupball_bringup.clock_node:main",
            "recorder_node = cupball_bringup.recorder_node:main",
        ],
    },
)
