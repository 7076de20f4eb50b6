from setuptools import find_packages, setup

package_name = "franka_sim_bridge"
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
    description="A MuJoCo simulator node that speaks the Franka driver's topics.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge = franka_sim_bridge.sim_bridge_node:main"
        ],
    },
)
