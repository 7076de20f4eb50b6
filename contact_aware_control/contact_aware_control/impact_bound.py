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

import coal
import numpy as np
import pinocchio as pin

from contact_aware_common.config import RobotConfig, SceneConfig
from contact_aware_common.robot_model import RobotModel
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
        self.sphere_r = np.array([r for _, r in spheres])
        # the broad phase places the spheres' centres with their joints' poses: the centre in
        # the joint's frame, and for each geometry its joint's index in ``joints``
        self.joints = sorted({gm.geometryObjects[i].parentJoint for i in self.robot_geoms})
        self.geom_joint = np.array([self.joints.index(gm.geometryObjects[i].parentJoint) for i in self.robot_geoms])
        self.sphere_c = np.array([np.append(gm.geometryObjects[i].placement.act(c), 1.0)  # homogeneous
                                  for i, (c, _) in zip(self.robot_geoms, spheres)])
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
        self.last_points = np.zeros((0, 3))   # their robot points p (world)
        self.last_normals = np.zeros((0, 3))  # and directions n (world)
        self._no_rows = np.full(self.max_rows, NO_ROW)

    def v_impact(self, f_bound: float) -> float:
        """m/s, the approach speed at which an impact peaks at ``f_bound``."""
        return float(f_bound) / self.Z

    def rows(self, f_bound: float) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)`` (max_rows x n, max_rows): the rows ``G a <= h`` of (2) at the model's last
        update (``RobotModel.update``); unused rows are zero with the bound ``NO_ROW``.

        The per-pair work is one coal distance (to the nominal box), and a second one (the
        point nearest to the grown box) for the nearest pairs only, those whose rows fit; the
        rest is done for all pairs and rows at once (the row of a point ``p`` of a link with origin ``o`` along ``n``:
        ``n^T J_p = n^T J_v + ((p - o) x n)^T J_w``, from ``v_p = v_o + w x (p - o)``)."""
        G = np.zeros((self.max_rows, self.n))
        h = self._no_rows.copy()
        self.last, self.last_points, self.last_normals = [], self.last_points[:0], self.last_normals[:0]
        model, data = self.model.model, self.model.data
        # broad phase: bounding spheres within the zone of a grown box
        oMi = data.oMi
        H = np.array([oMi[j].homogeneous for j in self.joints])[self.geom_joint]
        centres = np.einsum("gab,gb->ga", H[:, :3], self.sphere_c)           # world
        rel = ((centres - self.t) @ self.R)[:, None, :]                   # cabinet frame
        out = rel - np.minimum(np.maximum(rel, self.glo), self.ghi)
        gap = np.sqrt(np.einsum("gjc,gjc->gj", out, out))
        near_k, near_j = np.nonzero(gap - self.sphere_r[:, None] < self.zone)
        if not near_k.size:
            return G, h
        # narrow phase: the nearest points to the nominal box of every pair, and their distance
        # ``d`` to the grown box
        pin.updateGeometryPlacements(model, data, self.gm, self.gd)
        gm, gd, nominal, grown = self.gm, self.gd, self.pair_ids[0], self.pair_ids[1]
        pairs, P, C = [], [], []
        for k, j in zip(near_k.tolist(), near_j.tolist()):
            res = pin.computeDistance(gm, gd, nominal[k][j])
            if res.min_distance <= 0.0:
                continue  # touching the nominal box: a contact, the force bound's
            pairs.append((k, j))
            P.append(res.getNearestPoint1())
            C.append(res.getNearestPoint2())
        if not pairs:
            return G, h
        P = np.array(P)
        delta = (np.array(C) - P) @ self.R                                 # cabinet frame
        e = np.maximum(0.0, np.abs(delta) - self.infl)
        d = np.sqrt(np.einsum("ij,ij->i", e, e))
        keep = np.nonzero(d < self.zone)[0]
        keep = keep[np.argsort(d[keep], kind="stable")].tolist()           # the nearest first
        # the rows (pair, point, axis), the nearest pairs whose rows fit, up to the first that
        # does not: the point nearest to the nominal box, then the one nearest to the grown box
        # (computed only for those pairs), each along the axes the pair is outside on. One point
        # where p and p_g are the same (a repeated row leaves the QP's multipliers undetermined,
        # and proxsuite then ran out of iterations)
        rows_of, used = [], 0   # (pair index, axis, axes of the pair)
        points = []
        dl, pl = delta.tolist(), P.tolist()
        for i in keep:
            axes = [ax for ax, v in enumerate(dl[i]) if abs(v) > 1e-6]
            if not axes:
                continue
            k, j = pairs[i]
            pg = pin.computeDistance(gm, gd, grown[k][j]).getNearestPoint1().tolist()
            two = sum((a - b) ** 2 for a, b in zip(pg, pl[i])) >= 1e-6
            used += len(axes) * (2 if two else 1)
            if used > self.max_rows:
                break
            for pt in ((pl[i], pg) if two else (pl[i],)):
                for ax in axes:
                    rows_of.append((i, ax, len(axes)))
                    points.append(pt)
        r = len(rows_of)
        if not r:
            return G, h
        i = np.array([x[0] for x in rows_of])
        ax = np.array([x[1] for x in rows_of])
        pts = np.array(points)
        N = self.R.T[ax] * np.sign(delta[i, ax])[:, None]                  # world
        # on an edge or a corner the real face's normal may be any direction in the span of
        # the axes: each gets 1/sqrt(len(axes)) of the speed, so |v| <= v_impact
        share = 1.0 / np.sqrt(np.array([x[2] for x in rows_of], float))
        h[:r] = share * (self.v_impact(f_bound) + d[i] / self.brake_time)
        # the rows n^T J(q, p) of each point on its link (RobotModel.reduced_jacobians), read
        # through the impedance's lag
        link_of = [self.links[pairs[x][0]] for x in i.tolist()]
        G[:r] = self.inv_lag * self.model.reduced_jacobians(link_of, pts, N)
        links, names = self.links, self.box_names
        self.last = [(links[pairs[x][0]], names[pairs[x][1]], dist) for x, dist in zip(i.tolist(), d[i].tolist())]
        self.last_points, self.last_normals = pts, N
        return G, h
