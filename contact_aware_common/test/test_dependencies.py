"""Dependency direction (README, "Packages"): msgs <- common <- {control, planning, sim} <- bringup.

A robot install runs the controller and the estimator without the simulator: importing their
nodes must load neither MuJoCo nor the simulator package, and must not touch ``MUJOCO_GL``.
Each import runs in a fresh interpreter, so that nothing imported by the test session counts.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import xml.etree.ElementTree as ET

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ["contact_aware_common", "contact_aware_control", "contact_aware_planning",
            "franka_sim_bridge", "contact_aware_bringup"]
# The order of the graph: a package may depend only on packages to its left (msgs first).
ORDER = ["contact_aware_msgs", "contact_aware_common", "contact_aware_control",
         "contact_aware_planning", "franka_sim_bridge", "contact_aware_bringup"]


def _loaded_after_import(module: str) -> dict:
    code = ("import json, os, sys; import " + module + "; "
            "print(json.dumps({'mujoco': 'mujoco' in sys.modules, "
            "'sim': any(m.split('.')[0] == 'franka_sim_bridge' for m in sys.modules), "
            "'planning': any(m.split('.')[0] == 'contact_aware_planning' for m in sys.modules), "
            "'MUJOCO_GL': 'MUJOCO_GL' in os.environ}))")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", ["contact_aware_control.controller_node",
                                    "contact_aware_control.estimator_node",
                                    "contact_aware_control.localizer_node"])
def test_control_nodes_load_no_mujoco_and_no_simulator(module):
    loaded = _loaded_after_import(module)
    assert loaded == {"mujoco": False, "sim": False, "planning": False, "MUJOCO_GL": False}, loaded


def _exec_depends(pkg: str) -> set[str]:
    root = ET.parse(REPO / pkg / "package.xml").getroot()
    return {e.text for e in root if e.tag in ("depend", "exec_depend")}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_depends_only_on_packages_below_it(pkg):
    ours = {d for d in _exec_depends(pkg) if d in ORDER}
    # control and planning are siblings; neither may depend on the other, nor on the simulator
    allowed = {
        "contact_aware_common": {"contact_aware_msgs"},
        "contact_aware_control": {"contact_aware_msgs", "contact_aware_common"},
        "contact_aware_planning": {"contact_aware_msgs", "contact_aware_common"},
        "franka_sim_bridge": {"contact_aware_msgs", "contact_aware_common"},
        "contact_aware_bringup": set(ORDER) - {"contact_aware_bringup"},
    }[pkg]
    assert ours <= allowed, f"{pkg} depends on {sorted(ours - allowed)}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_imports_only_what_it_declares(pkg):
    """Every project package a module imports is an exec_depend of its package.xml."""
    import re

    declared = _exec_depends(pkg) | {pkg}
    imported = set()
    for f in (REPO / pkg / pkg).rglob("*.py"):
        for m in re.finditer(r"^\s*(?:from|import) (contact_aware_\w+|franka_sim_bridge)", f.read_text(), re.M):
            imported.add(m.group(1))
    assert imported <= declared, f"{pkg} imports {sorted(imported - declared)} without declaring them"
