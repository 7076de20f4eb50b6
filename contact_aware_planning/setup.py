import os

from setuptools import find_packages, setup

package_name = "contact_aware_planning"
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
    description="Elastic-band model, null-space goal optimisation and contact-aware BiTRRT behind a PlanReach action.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner = contact_aware_planning.planner_node:main",
        ],
    },
)
