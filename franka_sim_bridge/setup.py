import os

from setuptools import find_packages, setup

package_name = "franka_sim_bridge"
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]

# The repository's config/ is installed with this package (share/franka_sim_bridge/config),
# where franka_sim_bridge.config finds it after a colcon install.
_config = os.path.join("..", "config")  # relative to this package (colcon runs setup.py here)
for _root, _dirs, _files in os.walk(_config):
    _rel = os.path.relpath(_root, _config)
    _files = [os.path.join(_root, f) for f in _files if f.endswith(".yaml")]
    if _files:
        data_files.append((os.path.normpath(os.path.join("share", package_name, "config", _rel)), _files))

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Contact-aware team",
    maintainer_email="robotics@example.com",
    description="MuJoCo scene builder (Panda + cabinet + elastic bands) and a simulator node that speaks the Franka driver's topics.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge = franka_sim_bridge.sim_bridge_node:main"
        ],
    },
)
