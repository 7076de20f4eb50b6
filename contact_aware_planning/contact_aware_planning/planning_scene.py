"""The planner's own model of the world: the robot and the *nominal* cabinet (no pose error),
compiled by the same scene builder as the simulator, without the bands (they are modelled by
``contact_aware_common.band_model``). MuJoCo gives the robot's surface points (the collision meshes' vertices) and
the robot-cabinet collision check (MuJoCo's narrow phase on the planner's model, not a
hand-written test). ROS-free.
"""
from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import scipy.sparse

from contact_aware_common.config import RobotConfig, SceneConfig
from contact_aware_common.scene_builder import build_scene


class PlanningScene:
    def __init__(self, robot: RobotConfig, scene: SceneConfig, *, collision_margin=0.005):
        self.robot, self.scene = robot, scene
        no_bands = replace(scene, bands=[])
        self.sm = build_scene(robot, no_bands, apply_pose_error=False)
        self.model, self.data = self.sm.model, mujoco.MjData(self.sm.model)
        m = self.model
        self.margin = collision_margin
        m.geom_margin[list(self.sm.geom_object)] = collision_margin
        # surface points: every collision-mesh vertex of the robot, in its geom frame
        self.link_names = sorted(set(self.sm.geom_link.values()), key=robot.link_names.index
                                 if all(l in robot.link_names for l in self.sm.geom_link.values()) else str)
        geoms, local, link_idx = [], [], []
        for g, link in self.sm.geom_link.items():
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = m.geom_dataid[g]
                v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
                verts = m.mesh_vert[v0:v0 + nv]
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                s = m.geom_size[g]
                verts = np.array([[x, y, z] for x in (-s[0], s[0]) for y in (-s[1], s[1]) for z in (-s[2], s[2])])
            else:
                continue
            geoms.append(np.full(len(verts), g))
            local.append(np.asarray(verts, float))
            link_idx.append(np.full(len(verts), self.link_names.index(link)))
        self._pt_geom = np.concatenate(geoms)
        self._pt_local = np.concatenate(local)
        self.point_link = np.concatenate(link_idx)
        # P = S @ X: row n of the sparse S holds point n's local (x, y, z, 1) in the four columns
        # of its geom, X stacks each geom's [R^T; t] (4 x 3): one sparse product places every
        # point (3 times faster than gathering a rotation per point)
        self._geoms, col = np.unique(self._pt_geom, return_inverse=True)
        n = len(self._pt_geom)
        rows = np.repeat(np.arange(n), 4)
        cols = (4 * col[:, None] + np.arange(4)).ravel()
        vals = np.column_stack([self._pt_local, np.ones(n)]).ravel()
        self._selector = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n, 4 * len(self._geoms)))
        self._q = None
        self._P: dict[bytes, np.ndarray] = {}  # surface points of the last few q (read-only)
        self._hulls: dict[tuple, tuple] = {}   # inflate -> (model, data) of the grown cabinet
        self._near: dict[tuple, np.ndarray] = {}  # the last few answers of geoms_touching_grown_cabinet

    def set_q(self, q):
        q = np.asarray(q, float)
        if self._q is not None and np.array_equal(q, self._q):
            return
        self.data.qpos[self.sm.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        self._q = q.copy()

    def surface_points(self, q) -> np.ndarray:
        """World positions (N x 3) of the robot's surface points at q; ``point_link`` names them.
        The last 64 results are kept: a motion check compares each state with the one before,
        in coarse-to-fine order (``BandAwareMotionValidator.check``)."""
        key = np.asarray(q, float).tobytes()
        P = self._P.get(key)
        if P is None:
            self.set_q(q)
            g = self._geoms
            X = np.concatenate([self.data.geom_xmat[g].reshape(-1, 3, 3).transpose(0, 2, 1),
                                self.data.geom_xpos[g][:, None, :]], axis=1).reshape(-1, 3)
            P = np.ascontiguousarray(self._selector @ X)
            P.flags.writeable = False
            if len(self._P) >= 64:
                del self._P[next(iter(self._P))]
            self._P[key] = P
        return P

    def geoms_touching_grown_cabinet(self, q, inflate) -> np.ndarray:
        """Robot geom ids that touch the nominal cabinet with every box grown by ``inflate`` (m,
        on each side along the cabinet's x, y, z): the geoms that may touch the real cabinet
        within its pose uncertainty. MuJoCo's narrow phase on a second model (meshes as convex
        hulls, exact for faces between vertices)."""
        key = tuple(float(v) for v in inflate)
        qkey = (key, np.asarray(q, float).tobytes())
        hit = self._near.get(qkey)
        if hit is not None:  # a motion check asks for each piece's end and the next one's start
            return hit
        if key not in self._hulls:
            # the grown boxes are compiled, not written into a compiled model: MuJoCo's
            # broadphase keeps the bounding volumes of compile time, and a box grown after it
            # met nothing outside its nominal volume (a finger 1 cm in front of the bay floor
            # went unslowed at 0.22 m/s and hit the real floor, 2 cm closer, at 49 N)
            grow = 2.0 * np.asarray(key)  # Box.size is the full extent
            grown = replace(self.scene, bands=[],
                            boxes=[replace(b, size=np.asarray(b.size, float) + grow) for b in self.scene.boxes])
            sm = build_scene(self.robot, grown, apply_pose_error=False)
            self._hulls[key] = (sm, mujoco.MjData(sm.model))
        sm, d = self._hulls[key]
        d.qpos[sm.qpos_adr] = np.asarray(q, float)
        mujoco.mj_kinematics(sm.model, d)
        mujoco.mj_collision(sm.model, d)
        robot = [g for i in range(d.ncon) for g in (d.contact[i].geom[0], d.contact[i].geom[1])
                 if g in sm.geom_link]
        out = np.unique(np.array(robot, dtype=int))
        if len(self._near) >= 4:
            del self._near[next(iter(self._near))]
        self._near[qkey] = out
        return out

    def points_of_geoms(self, geoms) -> np.ndarray:
        """Mask of the surface points that belong to ``geoms``."""
        return np.isin(self._pt_geom, geoms)

    def in_collision(self, q) -> bool:
        """Robot against the nominal cabinet (closer than the collision margin counts)."""
        self.set_q(q)
        mujoco.mj_collision(self.model, self.data)
        return self.data.ncon > 0

    def ee_position(self, q) -> np.ndarray:
        self.set_q(q)
        return self.data.site_xpos[self.sm.ee_site].copy()
