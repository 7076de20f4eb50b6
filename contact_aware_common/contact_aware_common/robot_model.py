"""Kinematics of the arm from the robot description (pinocchio), in the config's joint order.

ROS-free. The example-robot-data URDF is loaded with pinocchio, the finger joints are locked, and
joints/frames are renamed for FR3 as in ``config/robots/fr3.yaml``. The reduced contact Jacobian
of the paper (Li et al., "Embracing Safe Contacts with Contact-aware Planning and Control") is ``Ju_i = n_i^T J(q, p_i)`` (1 x 7), with ``J(q, p)`` the translational Jacobian
of the point ``p`` (world = base frame) moving with link ``l_i``.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .config import RobotConfig


def point_jacobian_from(J: np.ndarray, origin: np.ndarray, point) -> np.ndarray:
    """3 x n translational Jacobian of a world ``point`` on a frame with Jacobian ``J`` (6 x n,
    world-aligned) and origin ``origin``: v_p = v_o + w x r  =>  J_p = J_v - [r]x J_w (the skew
    matrix: np.cross is slow on 3-vectors)."""
    r = np.asarray(point, float) - origin
    rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return J[:3] - rx @ J[3:]


def _floats3(v) -> list[float]:
    """A 3-vector as Python floats (ValueError for another size)."""
    x = v.tolist() if isinstance(v, np.ndarray) else [float(c) for c in v]
    if len(x) != 3:
        raise ValueError(f"expected a 3-vector, got {len(x)} entries")
    return x


class RobotModel:
    def __init__(self, robot: RobotConfig):
        self.robot = robot
        text = robot.urdf_file().read_text()
        if robot.rename_from:
            text = text.replace(f'"{robot.rename_from}', f'"{robot.rename_to}')
        full = pin.buildModelFromXML(text)
        keep = set(robot.joint_names)
        lock = [full.getJointId(n) for n in full.names[1:] if n not in keep]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        names = list(self.model.names[1:])
        if names != robot.joint_names:
            raise ValueError(f"robot description joints {names} differ from the config's {robot.joint_names}")
        self.data = self.model.createData()
        self.n = self.model.nq
        for link in robot.link_names + [robot.ee_frame]:
            if not self.model.existFrame(link):
                raise ValueError(f"robot description has no frame '{link}'")
        self._frame = {f.name: i for i, f in enumerate(self.model.frames)}
        # the links a contact can be on: every body of the description, the fingers included
        # (they are bodies of locked joints, not in the config's link_names)
        self.body_frames = frozenset(f.name for f in self.model.frames if f.type == pin.FrameType.BODY)
        self.ee_frame_id = self._frame[robot.ee_frame]
        # cross-check of the config against the description (Franka datasheet values)
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        if np.any(robot.q_min < lo - 1e-3) or np.any(robot.q_max > hi + 1e-3):
            raise ValueError("config joint limits exceed the robot description's limits")
        self._q = None
        self._fk_data = None

    def frame_id(self, name: str) -> int:
        try:
            return self._frame[name]
        except KeyError:
            raise ValueError(f"unknown frame '{name}'") from None

    def update(self, q):
        """Forward kinematics and joint Jacobians at q (call once per tick)."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self._q = q

    def ee_position(self, q) -> np.ndarray:
        """The end effector's position (m, world) at ``q``, from forward kinematics on a data
        object of its own: it leaves the tick's kinematics (``update``) untouched."""
        if self._fk_data is None:
            self._fk_data = self.model.createData()
        pin.framesForwardKinematics(self.model, self._fk_data, np.asarray(q, dtype=float))
        return self._fk_data.oMf[self.ee_frame_id].translation.copy()

    def frame_pose(self, name_or_id) -> pin.SE3:
        fid = name_or_id if isinstance(name_or_id, int) else self.frame_id(name_or_id)
        return self.data.oMf[fid]

    def frame_jacobian(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """6 x n Jacobian of ``link``'s frame (world-aligned, after update) and its origin."""
        fid = self.frame_id(link)
        return (pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED),
                self.data.oMf[fid].translation)

    def point_jacobian(self, link: str, point) -> np.ndarray:
        """3 x n translational Jacobian of a world point fixed to ``link`` (after update)."""
        return point_jacobian_from(*self.frame_jacobian(link), point)

    def reduced_jacobian(self, link: str, point, normal) -> np.ndarray:
        """Ju = n^T J(q, p): 1 x n row (``reduced_jacobians`` of one contact)."""
        return self.reduced_jacobians([link], [point], [normal])[0]

    def reduced_jacobians(self, links, points, normals) -> np.ndarray:
        """m x n rows ``Ju_i = n_i^T J(q, p_i)`` of m contacts at once (after update): with
        ``v_p = v_o + w x (p - o)``, ``n^T J_p = n^T J_v + ((p - o) x n)^T J_w``, the wrench
        ``(n, (p - o) x n)`` of each contact (in floats: numpy costs more than the arithmetic on
        3-vectors) against its link's frame Jacobian, one product for all rows."""
        m = len(links)
        if m == 0:
            return np.zeros((0, self.n))
        W, Js, frames = [], [], {}
        for link, p, n in zip(links, points, normals):
            if link not in frames:
                J, o = self.frame_jacobian(link)
                frames[link] = (J, o.tolist())
            J, (ox, oy, oz) = frames[link]
            px, py, pz = _floats3(p)
            nx, ny, nz = _floats3(n)
            ax, ay, az = px - ox, py - oy, pz - oz
            W.append((nx, ny, nz, ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx))
            Js.append(J)
        return np.einsum("ra,rab->rb", np.array(W), np.array(Js))

    def ee_jacobian(self) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, self.ee_frame_id,
                                    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
