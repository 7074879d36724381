"""Shim for colcon's ament_python build; all metadata lives in pyproject.toml."""

from setuptools import setup

setup(
    python_requires=">=3.11",  # colcon reads setup() options as Python literals
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/ridepsd"]),
        ("share/ridepsd", ["package.xml", "ros_pkg/ride_monitor.params.yaml"]),
    ],
)
