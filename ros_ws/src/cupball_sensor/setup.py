"""ament_python package cupball_sensor: builds with colcon in a ROS install and with pip elsewhere."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cupball_sensor"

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
    description="Sensor of the cup-and-ball loop: delayed, noisy observations of the true state.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sensor_node = cupball_sensor.sensor_node:main",
        ],
    },
)
