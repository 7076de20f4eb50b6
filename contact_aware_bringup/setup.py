import os

from setuptools import find_packages, setup

package_name = "contact_aware_bringup"
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Contact-aware team",
    maintainer_email="robotics@example.com",
    description="Plain-Python launchers, MCAP record and replay, and run reports.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "record = contact_aware_bringup.record:main",
            "play = contact_aware_bringup.play:main",
            "demo = contact_aware_bringup.demo:main",
            "report = contact_aware_bringup.report:main",
            "control_stack = contact_aware_bringup.control_stack:main",
            "trials = contact_aware_bringup.trials:main",
            "bag = contact_aware_bringup.bag:main",
            "planned_load = contact_aware_bringup.planned_load:main",
        ],
    },
)
