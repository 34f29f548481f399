"""ament_python package ppf_tma: a normal setuptools package that also installs ament-style.

``setup.cfg`` puts the node executables in ``lib/ppf_tma`` (where ``ros2 run`` looks); the
``resource/ppf_tma`` marker and ``package.xml`` go into the ament index and ``share/ppf_tma``.
"""

import runpy
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "ppf_tma"
# The dependencies' one home (also package.xml's keys); run on its own, before any install.
# ROS packages are not PyPI requirements: see that module's docstring.
DEPENDENCIES = runpy.run_path(str(Path(__file__).parent / PACKAGE / "dependencies.py"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={f"{PACKAGE}.core": ["presets.toml"], f"{PACKAGE}.interface": ["*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.xml")),
        (f"share/{PACKAGE}/dds", glob(f"{PACKAGE}/interface/*.xml")),
        (f"share/{PACKAGE}/msg_defs/msg", glob("msg_defs/msg/*.msg")),
    ],
    install_requires=DEPENDENCIES["runtime_requirements"](),
    extras_require={"test": DEPENDENCIES["test_requirements"]()},
    zip_safe=True,
    maintainer="ppf_tma developers",
    maintainer_email="dev@ppf-tma.invalid",
    description="Robust bearings-only TMA with the possibility particle filter",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ppf-tma = ppf_tma.cli:main",
            "tracker = ppf_tma.ros.tracker_node:main",
            "tracker_managed = ppf_tma.ros.tracker_managed:main",
            "sim = ppf_tma.ros.sim_node:main",
        ],
    },
)
