"""ROS 2 message definitions for MCAP schemas (``ros2msg`` encoding), ROS-free.

The definition of ``pkg/msg/Type`` is the package's ``share/<pkg>/msg/Type.msg`` followed by the
definitions of every message type it uses, each after a line of 80 ``=`` and ``MSG: pkg/msg/Dep``
(the format ``ros2 bag`` writes and Foxglove reads). Packages are looked up on
``AMENT_PREFIX_PATH``.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def normalize(datatype: str) -> str:
    """'sensor_msgs/JointState' or 'sensor_msgs/msg/JointState' -> 'sensor_msgs/msg/JointState'."""
    parts = datatype.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3:
        return datatype
    raise ValueError(f"not a message type name: {datatype!r}")


def msg_file(datatype: str) -> Path:
    pkg, kind, name = normalize(datatype).split("/")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            p = Path(prefix) / "share" / pkg / kind / f"{name}.msg"
            if p.exists():
                return p
    raise FileNotFoundError(f"no definition of {datatype} on AMENT_PREFIX_PATH")


def _dependencies(text: str, pkg: str) -> list[str]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype, rest = (line.split(None, 1) + [""])[:2]
        if "=" in rest.split()[0] if rest else False:
            continue  # constant
        base = re.sub(r"\[.*\]$", "", ftype)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        deps.append(normalize(base if "/" in base else f"{pkg}/{base}"))
    return deps


def definition(datatype: str) -> str:
    root = normalize(datatype)
    text = msg_file(root).read_text()
    out, seen = [text.rstrip("\n")], {root}
    queue = _dependencies(text, root.split("/")[0])
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dtext = msg_file(dep).read_text()
        out.append(f"{SEPARATOR}\nMSG: {dep}\n{dtext.rstrip()}")
        queue.extend(_dependencies(dtext, dep.split("/")[0]))
    return "\n".join(out) + "\n"
