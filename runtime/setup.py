"""catkin's Python set-up for the choreo_runtime ROS package (used by catkin_python_setup()).

Not a pip entry point: the toolchain's pyproject.toml at the repository root installs
choreo_runtime for development; this file installs both packages into a catkin workspace.
"""

from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(
    **generate_distutils_setup(
        packages=["choreo_runtime", "choreo_ros"],
        package_dir={"": "."},
        package_data={"choreo_runtime": ["plan.schema.json"]},
    )
)
