import os

from setuptools import find_packages, setup

package_name = "contact_aware_control"
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["params/*.yaml"]},  # the nodes' parameter schemas
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Contact-aware team",
    maintainer_email="robotics@example.com",
    description="Contact-aware control QP, online contact-stiffness estimation and contact force measurement and contact localisation from joint torques; controller, estimator and localiser nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = contact_aware_control.controller_node:main",
            "stiffness_estimator = contact_aware_control.estimator_node:main",
            "contact_localizer = contact_aware_control.localizer_node:main",
            "control_container = contact_aware_control.control_container:main",
        ],
    },
)
