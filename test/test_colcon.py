"""The workspace builds with colcon, as on a ROS 2 install, and runs from the install space.

colcon comes from PyPI (requirements-colcon.txt) into an environment of its own,
build/colcon-venv: colcon-core needs setuptools<80, the runtime environment pins a newer one.
The build runs against the runtime environment's ROS wheels (AMENT_PREFIX_PATH), with the
project's CMake include fix for the wheels' targets (README, "Building with colcon"). Then the
install space is checked: every executable in ``lib/<pkg>/``, the ament index, the config and
the parameter schemas; and a node is started from it, outside the source tree, reading its
config from ``share/``.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ["contact_aware_msgs", "contact_aware_common", "contact_aware_control", "contact_aware_planning",
            "franka_sim_bridge", "contact_aware_bringup"]
COLCON_VENV = REPO / "build" / "colcon-venv"


def _colcon() -> Path:
    """colcon from requirements-colcon.txt, installed once into build/colcon-venv."""
    exe = COLCON_VENV / "bin" / "colcon"
    stamp = COLCON_VENV / ".stamp"
    want = (REPO / "requirements-colcon.txt").read_text()
    if not exe.exists() or not stamp.exists() or stamp.read_text() != want:
        subprocess.run([_base_python(), "-m", "venv", "--clear", str(COLCON_VENV)], check=True)
        subprocess.run([str(COLCON_VENV / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                        "-r", str(REPO / "requirements-colcon.txt")], check=True)
        stamp.write_text(want)
    return exe


def _base_python() -> str:
    """The interpreter the runtime environment was made from (a venv of a venv would share the
    runtime's site-packages)."""
    return str(Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}")


def _sourced(install: Path, command: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """``command`` in bash after the README's sourcing order: the environment, then the install."""
    script = f"source {REPO / 'scripts' / 'env.sh'} && source {install / 'setup.bash'} && {command}"
    return subprocess.run(["bash", "-c", script], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")})


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = _colcon()
    work = tmp_path_factory.mktemp("colcon")
    cmd = [str(colcon), "--log-base", str(work / "log"), "build", "--paths", *[str(REPO / p) for p in PACKAGES],
           "--build-base", str(work / "build"), "--install-base", str(work / "install"),
           "--cmake-args", f"-DCMAKE_PROJECT_INCLUDE={REPO / 'cmake' / 'fix_wheel_include_dirs.cmake'}",
           f"-DPython3_EXECUTABLE={REPO / '.venv' / 'bin' / 'python'}", "-DBUILD_TESTING=OFF"]
    env = dict(os.environ, PATH=f"{REPO / '.venv' / 'bin'}:{os.environ['PATH']}", AMENT_PREFIX_PATH=str(REPO / ".venv"))
    r = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=1200, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert f"Summary: {len(PACKAGES)} packages finished" in r.stdout, r.stdout[-2000:]
    return work / "install"


def _executables(pkg: str) -> list[str]:
    setup = (REPO / pkg / "setup.py").read_text()
    return re.findall(r'"(\w+) = [\w.]+:main"', setup)


def test_install_space_has_every_executable_the_index_the_config_and_the_schemas(install):
    for pkg in PACKAGES:
        assert (install / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists(), pkg
        assert (install / pkg / "share" / pkg / "package.xml").exists(), pkg
        for exe in _executables(pkg) if pkg != "contact_aware_msgs" else []:
            f = install / pkg / "lib" / pkg / exe
            assert f.exists() and os.access(f, os.X_OK), f
            assert f.read_text().startswith("#!/usr/bin/env python3"), f  # the sourced environment's python
    assert _executables("contact_aware_control") == ["controller", "stiffness_estimator", "contact_localizer",
                                                      "control_container"]
    share = install / "contact_aware_common" / "share" / "contact_aware_common" / "config"
    for f in ("robots/panda.yaml", "robots/fr3.yaml", "scenes/stowing.yaml", "params/stowing.yaml"):
        assert (share / f).is_file(), f
    site = install / "contact_aware_control" / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    assert (site / "site-packages" / "contact_aware_control" / "params" / "controller.yaml").is_file()


def test_a_node_runs_from_the_install_space_with_the_config_in_share(install, tmp_path):
    """Outside the source tree, with the install sourced after the environment: the modules and
    the config are the install's, and the estimator node starts (it stops after 10 s: a loaded machine took more than 3 s to import it)."""
    r = _sourced(install, "python -c 'import contact_aware_common.config as c, contact_aware_control.controller_node "
                          "as n; print(c.__file__); print(c.config_dir()); print(n.SCHEMA)'", tmp_path, 120)
    assert r.returncode == 0, r.stderr
    module, config, schema = r.stdout.split()
    assert module.startswith(str(install)) and config == str(
        install / "contact_aware_common" / "share" / "contact_aware_common" / "config")
    assert schema.startswith(str(install))
    exe = install / "contact_aware_control" / "lib" / "contact_aware_control" / "stiffness_estimator"
    r = _sourced(install, f"timeout -s INT 10 {exe} --ros-args -p force_source:=joint_torque; true", tmp_path, 120)
    assert "stiffness estimator for panda, forces from joint_torque" in r.stdout + r.stderr, r.stdout + r.stderr
    # ros2 run contact_aware_control contact_localizer: the scene from the install's share
    exe = install / "contact_aware_control" / "lib" / "contact_aware_control" / "contact_localizer"
    r = _sourced(install, f"timeout -s INT 12 {exe}; true", tmp_path, 120)
    assert "contact localiser for panda in scene 'stowing'" in r.stdout + r.stderr, r.stdout + r.stderr
