"""Scene builder: robot description (example-robot-data URDF) + cabinet + elastic bands -> MuJoCo.

ROS-free. The robot's collision meshes are kept (the COLLADA visuals are dropped), every URDF
link stays a MuJoCo body (``fusestatic`` off) so contacts can be named after the link, and the
finger joints are frozen (the method controls the 7 arm joints only).

Joint impedance ``tau = Kq (q_cmd - q) - Dq dq + g(q)`` is realised with MuJoCo's own pieces:
one ``position`` actuator per joint (``kp = Kq``, ``kv = Dq``; the damping is integrated
implicitly by ``implicitfast``) and gravity compensation routed through the actuators
(``gravcomp`` bodies, ``actuatorgravcomp`` joints), so the joint's ``actuatorfrcrange`` clips the
total torque at the robot's torque limit, as the real drives do.

A band is a 1-D flex (``flexcomp dim=1``) pinned at both anchors, ``segments`` edges with
per-edge stiffness ``k_e = segments * k`` so that the whole band has axial stiffness ``k``; the
edges' rest length is set to ``rest_length / segments`` after compiling (pretension).

Collision filter: robot geoms collide with the cabinet and the bands only (no self-collision,
no band-cabinet contact at the anchors).

Friction: the robot's geoms are frictionless point contacts (``condim`` 1); the cabinet and
the bands carry ``condim`` 3 with the scene file's Coulomb coefficients (``cabinet.friction``,
``bands[i].friction``). MuJoCo takes the larger ``condim`` and the larger friction of a pair, so
every robot contact has the object's friction. The method neglects friction; the world does not.

Time step: ``build_scene(timestep=...)`` is the physics step, which the simulator makes a
fraction of the control period (substeps, see ``simulator.stable_substeps``).
"""
from __future__ import annotations

import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .config import RobotConfig, SceneConfig

CABINET_PREFIX = "cabinet/"


def _mujoco_warning(message: str) -> None:
    print(f"[mujoco] warning: {message}", file=sys.stderr, flush=True)


# MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the working directory (the
# user's); every process that builds a scene reports MuJoCo's warnings on stderr instead, which
# the launchers keep in the node's log. (The simulator also turns an unstable step into a fault.)
mujoco.set_mju_user_warning(_mujoco_warning)


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _quat_wxyz_from_matrix(R) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def _quat_x_to(direction) -> np.ndarray:
    """Quaternion (w, x, y, z) rotating the x-axis onto ``direction``."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, d)  # z -> d
    # compose with the rotation x -> z (about y by -90 deg)
    qx2z = np.array([np.cos(-np.pi / 4), 0.0, np.sin(-np.pi / 4), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, q, qx2z)
    return out


def robot_urdf_text(robot: RobotConfig) -> str:
    """The URDF prepared for MuJoCo: collision meshes with absolute paths, fingers fixed."""
    urdf_file = robot.urdf_file()
    text = urdf_file.read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    mesh_root = urdf_file.parent.parent  # .../panda_description
    text = re.sub(
        r'filename="package://[^"]*?/meshes/', f'filename="{mesh_root}/meshes/', text
    )
    text = text.replace('type="prismatic"', 'type="fixed"')
    if robot.rename_from:
        text = text.replace(f'"{robot.rename_from}', f'"{robot.rename_to}')
    compiler = ('<mujoco><compiler discardvisual="true" fusestatic="false" strippath="false" '
                'balanceinertia="true"/></mujoco>')
    return re.sub(r"(<robot[^>]*>)", r"\1" + compiler, text, count=1)


def build_mjcf(robot: RobotConfig, scene: SceneConfig | None, *, apply_pose_error: bool = True,
               timestep: float = 0.001) -> str:
    """MJCF text of robot + scene. ``apply_pose_error``: the real cabinet (simulator) or the
    nominal one (planner's model)."""
    spec = mujoco.MjSpec.from_string(robot_urdf_text(robot))
    root = ET.fromstring(spec.to_xml())
    root.set("model", f"{robot.name}_{scene.name if scene else 'alone'}")
    for tag in ("option", "default", "actuator", "keyframe", "size"):
        for el in root.findall(tag):
            root.remove(el)
    compiler = root.find("compiler")
    compiler.set("autolimits", "true")
    opt = ET.Element("option", timestep=f"{timestep:g}", integrator="implicitfast", cone="elliptic")
    root.insert(1, opt)
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "global", offwidth="1280", offheight="960")
    world = root.find("worldbody")

    base = world.find(f"body[@name='{robot.base_frame}']")
    if base is None:
        raise ValueError(f"robot description has no root link '{robot.base_frame}'")
    ET.SubElement(world, "light", pos="0.3 -1.5 2.5", dir="-0.2 0.6 -1", diffuse="0.8 0.8 0.8")
    ET.SubElement(world, "geom", name="floor", type="plane", size="3 3 0.05", pos="0 0 -0.001",
                  rgba="0.85 0.85 0.85 1", contype="0", conaffinity="0")

    joint_set = set(robot.joint_names)
    for body in base.iter("body"):
        body.set("gravcomp", "1")
    for g in base.iter("geom"):
        g.set("contype", "1")
        g.set("conaffinity", "0")
        g.set("condim", "1")
        g.set("friction", "0 0 0")
        g.set("rgba", "0.92 0.92 0.95 1")
    found = []
    for j in base.iter("joint"):
        name = j.get("name")
        if name in joint_set:
            i = robot.joint_names.index(name)
            j.set("armature", f"{robot.armature[i]:.9g}")
            j.set("actuatorgravcomp", "true")
            j.set("actuatorfrcrange", f"{-robot.tau_max[i]:.9g} {robot.tau_max[i]:.9g}")
            j.set("range", f"{robot.q_min[i]:.9g} {robot.q_max[i]:.9g}")
            found.append(name)
    missing = joint_set - set(found)
    if missing:
        raise ValueError(f"robot description has no joints {sorted(missing)}")
    ee = next((b for b in base.iter("body") if b.get("name") == robot.ee_frame), None)
    if ee is None:
        raise ValueError(f"robot description has no frame '{robot.ee_frame}'")
    ET.SubElement(ee, "site", name="ee", size="0.005")

    act = ET.SubElement(root, "actuator")
    for i, name in enumerate(robot.joint_names):
        ET.SubElement(act, "position", name=f"{name}_impedance", joint=name,
                      kp=f"{robot.stiffness[i]:.9g}", kv=f"{robot.damping[i]:.9g}")

    if scene is not None:
        _add_cabinet(world, scene, apply_pose_error)
        for band in scene.bands:
            _add_band(world, scene, band, apply_pose_error)
    return ET.tostring(root, encoding="unicode")


def _add_cabinet(world, scene: SceneConfig, apply_pose_error: bool):
    T = scene.cabinet_transform(apply_pose_error)
    cab = ET.SubElement(world, "body", name="cabinet", pos=_fmt(T[:3, 3]),
                        quat=_fmt(_quat_wxyz_from_matrix(T[:3, :3])))
    for box in scene.boxes:
        ET.SubElement(cab, "geom", name=CABINET_PREFIX + box.name, type="box",
                      pos=_fmt(box.pos), size=_fmt(box.size / 2), contype="0", conaffinity="1",
                      condim="3", friction=f"{scene.cabinet_friction:.9g} 0 0",
                      rgba="0.55 0.42 0.3 1", solref="0.01 1")


def _add_band(world, scene: SceneConfig, band, apply_pose_error: bool):
    b0, b1 = scene.band_anchors(band, apply_pose_error)
    n = band.segments
    dist = float(np.linalg.norm(b1 - b0))
    fc = ET.SubElement(world, "flexcomp", name=band.name, type="grid", count=f"{n + 1} 1 1",
                       spacing=f"{dist / n:.9g} 1 1", pos=_fmt((b0 + b1) / 2),
                       quat=_fmt(_quat_x_to(b1 - b0)), radius=f"{band.radius:.9g}", dim="1",
                       mass=f"{band.mass:.9g}", rgba="0.9 0.2 0.15 1")
    ET.SubElement(fc, "edge", stiffness=f"{band.stiffness * n:.9g}", damping=f"{band.damping:.9g}")
    ET.SubElement(fc, "contact", contype="0", conaffinity="1", condim="3", selfcollide="none",
                  friction=f"{band.friction:.9g} 0 0", solref="0.004 1")
    ET.SubElement(fc, "pin", id=f"0 {n}")


@dataclass
class SceneModel:
    """A compiled scene with the index maps the simulator and the tests need."""

    model: mujoco.MjModel
    robot: RobotConfig
    scene: SceneConfig | None
    qpos_adr: np.ndarray = field(init=False)
    dof_adr: np.ndarray = field(init=False)
    geom_link: dict = field(init=False)     # robot geom id -> link name
    geom_object: dict = field(init=False)   # cabinet geom id -> object name
    flex_object: dict = field(init=False)   # flex id -> band name
    ee_site: int = field(init=False)
    link_body: dict = field(init=False)

    def __post_init__(self):
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.robot.joint_names]
        self.qpos_adr = np.array([m.jnt_qposadr[j] for j in jid])
        self.dof_adr = np.array([m.jnt_dofadr[j] for j in jid])
        robot_bodies = set()
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.robot.base_frame)
        self.link_body = {}
        for b in range(m.nbody):
            r = b
            while r != 0 and r != base:
                r = m.body_parentid[r]
            if r == base:
                robot_bodies.add(b)
                self.link_body[m.body(b).name] = b
        self.geom_link, self.geom_object = {}, {}
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            if b in robot_bodies:
                self.geom_link[g] = m.body(b).name
            elif m.geom(g).name.startswith(CABINET_PREFIX):
                self.geom_object[g] = m.geom(g).name
        self.flex_object = {f: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_FLEX, f) for f in range(m.nflex)}
        self.ee_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ee")
        if self.scene is not None:
            for f, name in self.flex_object.items():
                band = self.scene.band(name)
                e0, ne = m.flex_edgeadr[f], m.flex_edgenum[f]
                m.flexedge_length0[e0:e0 + ne] = band.rest_length / ne

    def band_vertices(self, data: mujoco.MjData, name: str) -> np.ndarray:
        f = next(k for k, v in self.flex_object.items() if v == name)
        v0, nv = self.model.flex_vertadr[f], self.model.flex_vertnum[f]
        return data.flexvert_xpos[v0:v0 + nv].copy()


def build_scene(robot: RobotConfig, scene: SceneConfig | None, *, apply_pose_error: bool = True,
                timestep: float = 0.001) -> SceneModel:
    xml = build_mjcf(robot, scene, apply_pose_error=apply_pose_error, timestep=timestep)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:
        raise ValueError(f"MuJoCo could not compile the scene: {e}") from e
    return SceneModel(model, robot, scene)
