import os

from setuptools import find_packages, setup

package_name = "contact_aware_common"
data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
    ("share/" + package_name, ["package.xml"]),
]

# The repository's config/ (robot and scene files) is installed with this package, in
# share/contact_aware_common/config, where contact_aware_common.config finds it after a colcon install.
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
    description="What simulator, controller and planner share: robot and scene configuration with their files, topic names and QoS, joint-state conversion, the robot's kinematics and the MuJoCo scene builder.",
    license="Apache-2.0",
)
