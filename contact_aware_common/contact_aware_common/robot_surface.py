"""The robot's surface as points fixed to its links, from the robot description's collision
geometry (pinocchio + coal), ROS-free and MuJoCo-free: what the contact localiser (and any node
of a robot install) uses where the planner uses its MuJoCo ``PlanningScene``.

The points are the vertices of every collision mesh and the corners of every collision box of
the URDF (example-robot-data's panda: one STL mesh per link, four boxes per finger), expressed
once in the frame of the body they belong to. At a configuration q their world positions are
``p = oMf[link] * p_local`` from the forward kinematics of ``RobotModel``, so a point chosen at
one state (a contact candidate) can be followed to the next states and its Jacobian taken
there.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .config import RobotConfig
from .robot_model import RobotModel


def _geometry_vertices(geom) -> np.ndarray | None:
    """Vertices (k x 3) of a coal collision geometry in its own frame; None for a shape that is
    neither a mesh nor a box."""
    if hasattr(geom, "vertices") and hasattr(geom, "num_vertices"):
        return np.asarray(geom.vertices(), float).reshape(-1, 3)
    if hasattr(geom, "halfSide"):
        h = np.asarray(geom.halfSide, float)
        return np.array([[x, y, z] for x in (-h[0], h[0]) for y in (-h[1], h[1]) for z in (-h[2], h[2])])
    return None


def collision_geometry(robot: RobotConfig, pin_model=None):
    """The robot description's collision geometry (``pin.GeometryModel``, coal shapes) and the
    pinocchio model it is attached to: ``pin_model`` (e.g. ``RobotModel.model``, the reduced
    arm), else the description's full model."""
    urdf = robot.urdf_file()
    text = urdf.read_text()
    if robot.rename_from:
        text = text.replace(f'"{robot.rename_from}', f'"{robot.rename_to}')
    model = pin_model if pin_model is not None else pin.buildModelFromXML(text)
    share = urdf.parents[len(robot.urdf_path.split("/"))]  # the directory holding the package
    return pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION, package_dirs=[str(share)]), model


class RobotSurface:
    """``points(q)``: world positions (N x 3) of the surface points; ``point_link[i]`` indexes
    ``link_names`` (every body with collision geometry, the fingers included)."""

    def __init__(self, robot: RobotConfig, model: RobotModel | None = None):
        self.robot = robot
        self.model = model or RobotModel(robot)
        urdf = robot.urdf_file()
        geoms, full = collision_geometry(robot)
        data = full.createData()
        q0 = pin.neutral(full)
        pin.framesForwardKinematics(full, data, q0)
        gdata = geoms.createData()
        pin.updateGeometryPlacements(full, data, geoms, gdata, q0)
        links, local, idx = [], [], []
        for k, obj in enumerate(geoms.geometryObjects):
            v = _geometry_vertices(obj.geometry)
            body = full.frames[obj.parentFrame].name
            if v is None or len(v) == 0 or not self.model.model.existFrame(body):
                continue
            oMg, oMb = gdata.oMg[k], data.oMf[full.getFrameId(body)]
            world = v @ oMg.rotation.T + oMg.translation
            if body not in links:
                links.append(body)
            local.append((world - oMb.translation) @ oMb.rotation)
            idx.append(np.full(len(v), links.index(body)))
        if not local:
            raise ValueError(f"robot description {urdf.name} has no collision meshes or boxes")
        order = [l for l in robot.link_names if l in links] + [l for l in links if l not in robot.link_names]
        remap = np.array([order.index(l) for l in links])
        self.link_names = order
        self.point_link = remap[np.concatenate(idx)]
        self.local = np.concatenate(local)
        self._frame = [self.model.frame_id(l) for l in self.link_names]

    def __len__(self):
        return len(self.local)

    def points(self, q=None) -> np.ndarray:
        """World positions at q (forward kinematics first); q None: at the model's last update."""
        if q is not None:
            self.model.update(q)
        R = np.empty((len(self.link_names), 3, 3))
        t = np.empty((len(self.link_names), 3))
        for i, f in enumerate(self._frame):
            M = self.model.data.oMf[f]
            R[i], t[i] = M.rotation, M.translation
        L = self.point_link
        return np.einsum("nij,nj->ni", R[L], self.local) + t[L]

    def to_local(self, link: str, world_point) -> np.ndarray:
        """The link-frame coordinates of a world point (at the model's last update)."""
        return self.model.frame_pose(link).actInv(np.asarray(world_point, float))

    def to_world(self, link: str, local_point) -> np.ndarray:
        return self.model.frame_pose(link).act(np.asarray(local_point, float))
