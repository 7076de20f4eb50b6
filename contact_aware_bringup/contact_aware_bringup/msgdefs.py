"""ROS 2 message definitions for MCAP schemas (``ros2msg`` encoding), ROS-free.

The definition of ``pkg/msg/Type`` is the package's ``share/<pkg>/msg/Type.msg`` followed by the
definitions of every message type it uses, each after a line of 80 ``=`` and ``MSG: pkg/msg/Dep``
(the format ``ros2 bag`` writes and Foxglove reads). Packages are looked up on
``AMENT_PREFIX_PATH``.

The message types of an action's topics (``pkg/action/Name_FeedbackMessage`` on
``<action>/_action/feedback``) have no ``.msg`` file: their text is taken from the sections of
``share/<pkg>/action/Name.action`` (``Name_Goal``, ``Name_Result``, ``Name_Feedback``) and, for
the feedback message, ``unique_identifier_msgs/UUID goal_id`` followed by the feedback, as
rosidl generates it. :func:`type_hash` reads the RIHS01 type hash from the package's type
description (``share/<pkg>/<kind>/<Name>.json``, written by rosidl), for ``metadata.yaml``.
"""
from __future__ import annotations

import json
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


def _share_file(pkg: str, kind: str, name: str, ext: str) -> Path:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            p = Path(prefix) / "share" / pkg / kind / f"{name}.{ext}"
            if p.exists():
                return p
    raise FileNotFoundError(f"no definition of {pkg}/{kind}/{name} on AMENT_PREFIX_PATH "
                            f"(looked for share/{pkg}/{kind}/{name}.{ext})")


def msg_file(datatype: str) -> Path:
    pkg, kind, name = normalize(datatype).split("/")
    return _share_file(pkg, kind, name, "msg")


ACTION_SECTIONS = {"Goal": 0, "Result": 1, "Feedback": 2}


def _text(datatype: str) -> str:
    """The .msg text of a message type, action parts included. In the text of a feedback message
    the feedback's type is written ``pkg/Name_Feedback``: the .msg syntax has no field type with
    the ``action`` namespace, so its definition follows as ``MSG: pkg/msg/Name_Feedback``."""
    pkg, kind, name = normalize(datatype).split("/")
    if kind == "msg":
        try:
            return msg_file(datatype).read_text()
        except FileNotFoundError:
            if name.rpartition("_")[2] not in ACTION_SECTIONS:
                raise
    elif kind != "action":
        return msg_file(datatype).read_text()
    base, _, part = name.rpartition("_")
    if part == "FeedbackMessage":
        return f"unique_identifier_msgs/UUID goal_id\n{pkg}/{base}_Feedback feedback\n"
    if part not in ACTION_SECTIONS:
        raise FileNotFoundError(f"{datatype} is not a message of an action's topics")
    sections = re.split(r"^---\s*$", _share_file(pkg, "action", base, "action").read_text(), flags=re.M)
    return sections[ACTION_SECTIONS[part]].strip("\n") + "\n"


def type_hash(datatype: str) -> str:
    """The RIHS01 hash of the type, or '' when its type description is not installed."""
    pkg, kind, name = normalize(datatype).split("/")
    base = name.rpartition("_")[0] if kind == "action" and "_" in name else name
    for n in (name, base):
        try:
            doc = json.loads(_share_file(pkg, kind, n, "json").read_text())
        except (FileNotFoundError, ValueError):
            continue
        for h in doc.get("type_hashes", []):
            if h.get("type_name") == f"{pkg}/{kind}/{name}":
                return h.get("hash_string", "")
    return ""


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
    text = _text(root)
    out, seen = [text.rstrip("\n")], {root}
    queue = _dependencies(text, root.split("/")[0])
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dtext = _text(dep)
        out.append(f"{SEPARATOR}\nMSG: {dep}\n{dtext.rstrip()}")
        queue.extend(_dependencies(dtext, dep.split("/")[0]))
    return "\n".join(out) + "\n"
