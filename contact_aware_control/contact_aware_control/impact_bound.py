"""The impact bound of execution (docs/method.md, M11): how fast the robot's surface may approach the nominal cabinet.

The planner slows its trajectory where a robot point may touch the real cabinet (the nominal
boxes grown by the pose uncertainty ``impact_distance``) to the impact speed

    v_impact = f_max / Z                               (postprocess.impact_speed)

at which a rigid impact peaks at f_max (``Z``: the robot's impact impedance, N s/m). The
controller's QP does not follow the plan exactly: it yields to keep the contact forces under
their bound, and in a trial it moved a finger down at 0.13 m/s, 3 cm below the plan, to relieve
a band at its load bound, and hit the bay floor at 72 N (f_max 20 N). So the QP bounds the
approach speed of the robot's surface itself, at the measured state, with a velocity damper
(Faverjon and Tournassoud's, as in Kanehiro et al.'s collision avoidance QP): a point at a
distance ``d`` outside the grown box, and every point inside it, approaches its nominal box at
most at

    v_n <= v_impact + max(0, d) / T_brake                                         (1)

so that a point slows down to v_impact over the last ``T_brake`` seconds before it may meet
the real cabinet. Not in the paper (its QP knows the measured contacts only).

The QP's decision is the quasi-static state of the next tick, ``q' = q + a``. The joint
impedance ``tau = Kq (q_cmd - q) - Dq dq`` moves the arm towards it at ``dq = Dq^-1 Kq a``
(the first-order, overdamped reading of the impedance, whose lag ``Dq / Kq`` is 0.08 s on the
shoulder and 0.3 s on the wrist of a Panda; the controller's velocity feedforward aims ahead by
that lag). A point ``p`` of link ``l`` then moves along a unit direction ``n`` at
``v_n = n^T J(q, p) Dq^-1 Kq a``, and (1) is the row

    g^T a <= h,   g = Dq^-1 Kq J(q, p)^T n,   h = v_impact + max(0, d) / T_brake       (2)

The geometry is exact: for every robot collision geometry (the description's meshes as convex
hulls, the finger boxes) whose bounding sphere is within ``zone`` of a grown box, coal gives
the nearest points ``p`` (robot) and ``c`` (nominal box) and their distance, and the robot's
point ``p_g`` nearest to the grown box. The real box is the nominal one moved by up to ``impact_distance`` along the cabinet's axes (a yaw of 0.05 rad
tilts its faces by as much), so a face of it may stand anywhere in the gap between ``p`` and
``c``: the rows bound the approach along each cabinet axis ``e_k`` on which ``p`` lies outside
the nominal box, ``n = sign((c - p)_k) e_k``, and ``d`` is the distance from ``p`` to the grown
box, ``|max(0, |c - p| - impact_distance)|`` per axis. Where ``p`` is outside the box on
``k`` axes (beside an edge or a corner), the real face's normal may lie anywhere in their span,
so each axis gets ``1/sqrt(k)`` of the bound and the speed along any such normal stays under
(1). A robot surface already touching the nominal box is a contact (the force bound's) and gets
no rows. The real face meets the robot somewhere between ``p`` and ``p_g``, whose speeds differ
where the link turns, so both points get the rows (in ``test_impact`` the wrist's peak on the
displaced ceiling was the same with ``p`` alone, 17.5 N against f_max 15 N: what remains there is
the arm's lead pressing on after the impact, not the approach). At most ``max_rows`` rows, the
nearest first. The rows have a slack in the QP
(``control_qp.add_impact_bound``, in force units): a row that cannot hold within one tick's
command step (a command far ahead of the arm) costs as a force above its bound, ``Z`` times the
speed above (2).
"""
from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin

from contact_aware_common.config import RobotConfig, SceneConfig
from contact_aware_common.robot_model import RobotModel, point_jacobian_from
from contact_aware_common.robot_surface import collision_geometry

from .control_qp import NO_ROW



def _bounding_sphere(geom) -> tuple[np.ndarray, float]:
    """Centre (geometry frame) and radius of a sphere holding a coal convex hull or box."""
    if isinstance(geom, coal.Box):
        return np.zeros(3), float(np.linalg.norm(geom.halfSide))
    V = np.asarray(geom.points(), float).reshape(-1, 3)
    c = 0.5 * (V.min(axis=0) + V.max(axis=0))
    return c, float(np.linalg.norm(V - c, axis=1).max())


class ImpactBound:
    """Rows (2) of the robot's surface near the nominal cabinet of ``scene`` (its boxes in the
    cabinet frame without the pose error: what a controller can know).

    ``impact_distance``: the cabinet's pose uncertainty (m, along its x, y, z), as the
    planner's; ``impact_impedance``: ``Z`` (N s/m), as the planner's; ``brake_time``:
    ``T_brake`` (s); ``zone``: how far outside the grown boxes (m) rows are made."""

    def __init__(self, robot: RobotConfig, scene: SceneConfig, model: RobotModel, *,
                 impact_distance=(0.06, 0.06, 0.01), impact_impedance=1100.0, brake_time=0.1,
                 zone=0.05, max_rows=16):
        infl = np.broadcast_to(np.asarray(impact_distance, float), (3,)).copy()
        if not (np.all(np.isfinite(infl)) and np.all(infl >= 0)):
            raise ValueError("impact_distance must be three finite values >= 0 (m)")
        for name, v in (("impact_impedance", impact_impedance), ("brake_time", brake_time), ("zone", zone)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"impact bound: {name} must be > 0, got {v}")
        if int(max_rows) < 1:
            raise ValueError("impact bound: max_rows must be >= 1")
        if not scene.boxes:
            raise ValueError(f"scene '{scene.name}' has no cabinet boxes")
        self.model, self.n = model, robot.n
        self.infl = infl
        self.Z = float(impact_impedance)
        self.brake_time, self.zone, self.max_rows = float(brake_time), float(zone), int(max_rows)
        self.inv_lag = np.asarray(robot.stiffness, float) / np.asarray(robot.damping, float)  # Kq / Dq
        T = scene.cabinet_transform(with_error=False)
        self.R, self.t = T[:3, :3], T[:3, 3]
        gm, _ = collision_geometry(robot, model.model)
        # the moving geometries (not on the base), meshes as their convex hulls
        self.robot_geoms, self.links, spheres = [], [], []
        for i, obj in enumerate(gm.geometryObjects):
            if obj.parentJoint == 0:
                continue
            if isinstance(obj.geometry, coal.BVHModelBase):
                obj.geometry.buildConvexRepresentation(False)
                obj.geometry = obj.geometry.convex
            self.robot_geoms.append(i)
            self.links.append(model.model.frames[obj.parentFrame].name)
            spheres.append(_bounding_sphere(obj.geometry))
        self.sphere_c = np.array([c for c, _ in spheres])
        self.sphere_r = np.array([r for _, r in spheres])
        self.box_names = [b.name for b in scene.boxes]
        pos = np.array([b.pos for b in scene.boxes], float)
        half = np.array([b.size for b in scene.boxes], float) / 2
        self.lo, self.hi = pos - half, pos + half       # cabinet frame
        self.glo, self.ghi = self.lo - infl, self.hi + infl  # the grown boxes
        # collision pairs of every moving geometry with every nominal box and grown box
        # pair_ids[g][k][j]: robot geometry k with box j, nominal (g 0) or grown (g 1)
        self.pair_ids = [[[0] * len(scene.boxes) for _ in self.robot_geoms] for _ in range(2)]
        for j, b in enumerate(scene.boxes):
            M = pin.SE3(self.R, self.R @ pos[j] + self.t)
            for g, grow in enumerate((0.0, 2.0 * infl)):
                box = coal.Box(*(np.asarray(b.size, float) + grow))
                gid = gm.addGeometryObject(pin.GeometryObject(f"cabinet/{b.name}/{g}", 0, 0, M, box))
                for k, rid in enumerate(self.robot_geoms):
                    self.pair_ids[g][k][j] = len(gm.collisionPairs)
                    gm.addCollisionPair(pin.CollisionPair(rid, gid))
        self.gm, self.gd = gm, pin.GeometryData(gm)
        self.last: list[tuple[str, str, float]] = []  # (link, box, d) of the last rows

    def v_impact(self, f_bound: float) -> float:
        """m/s, the approach speed at which an impact peaks at ``f_bound``."""
        return float(f_bound) / self.Z

    def rows(self, f_bound: float) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)`` (max_rows x n, max_rows): the rows ``G a <= h`` of (2) at the model's last
        update (``RobotModel.update``); unused rows are zero with the bound ``NO_ROW``."""
        G = np.zeros((self.max_rows, self.n))
        h = np.full(self.max_rows, NO_ROW)
        self.last = []
        pin.updateGeometryPlacements(self.model.model, self.model.data, self.gm, self.gd)
        oMg = self.gd.oMg
        centres = np.array([oMg[i].act(c) for i, c in zip(self.robot_geoms, self.sphere_c)])
        rel = ((centres - self.t) @ self.R)[:, None, :]                   # cabinet frame
        gap = np.linalg.norm(rel - np.clip(rel, self.glo, self.ghi), axis=2)
        near_k, near_j = np.nonzero(gap - self.sphere_r[:, None] < self.zone)
        found = []
        results, pairs, infl = self.gd.distanceResults, self.pair_ids, self.infl
        for k, j in zip(near_k.tolist(), near_j.tolist()):
            pid = pairs[0][k][j]
            pin.computeDistance(self.gm, self.gd, pid)
            res = results[pid]
            if res.min_distance <= 0.0:
                continue  # touching the nominal box: a contact, the force bound's
            p, c = res.getNearestPoint1(), res.getNearestPoint2()
            delta = (c - p) @ self.R                                      # cabinet frame
            e = np.maximum(0.0, np.abs(delta) - infl)
            d = math.sqrt(e @ e)
            if d >= self.zone:
                continue
            gid = pairs[1][k][j]
            pin.computeDistance(self.gm, self.gd, gid)
            p_g = results[gid].getNearestPoint1()
            # one point where both are the same (a repeated row leaves the QP's multipliers
            # undetermined, and proxsuite then ran out of iterations)
            g = p_g - p
            points = (p,) if math.sqrt(g @ g) < 1e-3 else (p, p_g)
            found.append((d, k, j, delta, points))
        found.sort(key=lambda x: x[0])
        v0 = self.v_impact(f_bound)
        r = 0
        jacobians = {}  # one frame Jacobian per link (RobotModel.point_jacobian's, shared)
        for d, k, j, delta, points in found:
            axes = np.nonzero(np.abs(delta) > 1e-6)[0]
            if r + len(points) * len(axes) > self.max_rows:
                break
            # on an edge or a corner the real face's normal may be any direction in the span
            # of the axes: each gets 1/sqrt(len(axes)) of the speed, so |v| <= v_impact
            share = 1.0 / np.sqrt(len(axes))
            link = self.links[k]
            if link not in jacobians:
                jacobians[link] = self.model.frame_jacobian(link)
            Jf, origin = jacobians[link]
            for p in points:
                J = point_jacobian_from(Jf, origin, p)
                for ax in axes:
                    n_world = self.R[:, ax] * np.sign(delta[ax])
                    G[r] = self.inv_lag * (J.T @ n_world)
                    h[r] = share * (v0 + d / self.brake_time)
                    self.last.append((link, self.box_names[j], d))
                    r += 1
        return G, h
