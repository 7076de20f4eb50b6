"""Simplified elastic-band model (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

A band ``(b0, b1, d_b, L)`` in interaction mode ``sigma`` (1: the robot is above the band, which
wraps under it; 2: below, the band wraps over it). Only the part of the robot that has crossed
the band's rest plane (the vertical plane through b0 and b1) and lies within the band's span can
deform it. ``L`` is the length of the shortest path from b0 to b1 that does not penetrate the
robot surface on the mode's side.

The robot surface is the set of collision-mesh vertices (``PlanningScene``), offset by the band
radius. In the band plane (coordinate ``s`` along b0->b1, ``h`` up), the taut band is the lower
(mode 1) or upper (mode 2) boundary of the convex hull of the anchors and the crossing points,
so the graph of the robot surface is built on the hull's vertices (scipy ``ConvexHull``): an
edge joins two nodes when no surface point lies on the wrong side of the segment between them,
its weight is the 3-D distance, and scipy's Dijkstra (``csgraph.dijkstra``) finds the band.
The path's interior vertices are the contacts: the link they belong to, the point, the normal
(force on the robot: the sum of the unit vectors to the two neighbours, pointing away from the
robot) and ``dL/dq`` from the point Jacobians, ``dL/dq = sum_k u_k^T (J_{k+1} - J_k)``.

With the band's axial stiffness ``k`` and free (unstretched) length ``L_free`` the state also
carries the band's force on the robot, for a frictionless string: the tension
``T = k max(0, L - L_free)`` is the same along the band, and a contact where the band turns
from direction ``u`` to ``v`` (unit vectors to the two neighbours) is pressed with
``T |u + v|``. The band's *load* is the sum over its contacts, ``T sum_k |u_k + v_k|``, taken in
the band's rest plane (``s``, ``h``): the nodes are surface points at different depths, and a
real band does not hold the zig-zag of the 3-D polyline across its plane; it slides to the
planar wrap. The paper's model has only the length; the load is what the controller's force
bound ``f' <= f_max`` will meet when the robot follows the plan (README, "The planner").
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import ConvexHull, QhullError

NO_CONTACT, ABOVE, BELOW = 0, 1, 2


@dataclass
class BandState:
    length: float
    rest_length: float           # |b1 - b0|
    max_length: float
    path: np.ndarray             # (K, 3) b0, contact points..., b1
    contact_links: list = field(default_factory=list)
    contact_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_index: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # surface point ids
    deformation: np.ndarray = field(default_factory=lambda: np.zeros(3))         # d_b, unit (0 if none)
    tension: float = 0.0         # N, T = k max(0, L - L_free) (0 without a stiffness)
    load: float = 0.0            # N, T sum_k |u_k + v_k| in the band's plane: its force on the robot

    @property
    def stretch(self) -> float:
        """L / L_max (<= 1 is a valid band state)."""
        return self.length / self.max_length

    @property
    def deformation_length(self) -> float:
        return self.length - self.rest_length


class BandModel:
    def __init__(self, b0, b1, max_length, radius=0.004, up=(0.0, 0.0, 1.0), stiffness=0.0, free_length=0.0):
        """``stiffness`` (N/m, axial, whole band) and ``free_length`` (m, unstretched): the
        tension and load of the states; 0 (the default) leaves both at 0."""
        self.b0, self.b1 = np.asarray(b0, float), np.asarray(b1, float)
        self.max_length, self.radius = float(max_length), float(radius)
        self.stiffness, self.free_length = float(stiffness), float(free_length)
        axis = self.b1 - self.b0
        self.L0 = float(np.linalg.norm(axis))
        self.e_s = axis / self.L0
        up = np.asarray(up, float)
        h = up - (up @ self.e_s) * self.e_s
        if np.linalg.norm(h) < 1e-6:  # a band along "up" (vertical): "up" of its plane is x
            h = np.array([1.0, 0.0, 0.0]) - self.e_s[0] * self.e_s
        self.e_h = h / np.linalg.norm(h)
        self.e_n = np.cross(self.e_s, self.e_h)  # normal of the rest plane

    def crossing_side(self, points) -> np.ndarray:
        """Signed distance of points from the rest plane (sign: side of e_n)."""
        return (points - self.b0) @ self.e_n

    def evaluate(self, points, point_link, link_names, mode, *, robot_side=-1.0) -> BandState:
        """``points``: robot surface (N x 3); ``robot_side``: sign of the robot base's side of
        the rest plane (points on the other side have crossed it)."""
        state = BandState(self.L0, self.L0, self.max_length, np.vstack([self.b0, self.b1]),
                          tension=self.stiffness * max(0.0, self.L0 - self.free_length))
        if mode not in (ABOVE, BELOW):
            return state
        cross = ((points - self.b0) @ self.e_n) * robot_side
        crossed = np.nonzero(cross < 0)[0]
        if crossed.size == 0:
            return state
        rel = points[crossed] - self.b0
        s = rel @ self.e_s
        h = rel @ self.e_h
        sign = 1.0 if mode == ABOVE else -1.0           # robot above: band below the points
        hs = sign * h - self.radius                     # height above the band line, offset
        keep = (s > 0) & (s < self.L0) & (hs < 0)        # points the straight band would cut
        if not np.any(keep):
            return state
        cand = crossed[keep]
        s, hs = s[keep], hs[keep]
        # 2-D hull of anchors + candidates (in the band plane, the "down" side is -sign*h)
        P2 = np.column_stack([np.r_[0.0, self.L0, s], np.r_[0.0, 0.0, hs]])
        try:
            hull = ConvexHull(P2)
            nodes = np.unique(hull.vertices)
        except QhullError:
            nodes = np.arange(len(P2))
        nodes = nodes[(nodes < 2) | (P2[nodes, 1] < 0)]
        nodes = np.r_[0, 1, nodes[nodes >= 2]] if 0 in nodes and 1 in nodes else np.unique(np.r_[0, 1, nodes])
        pts2 = P2[nodes]
        # 3-D positions of the nodes: anchors, and the surface points offset by the band radius
        X = np.vstack([self.b0, self.b1,
                       points[cand[nodes[2:] - 2]] - sign * self.radius * self.e_h])
        # Edge i-j (left to right in s) is valid when no node lies below the segment: the band
        # would cut the robot there. Checking the hull's nodes is exact (a point below a chord
        # of the lower hull implies a hull vertex below it). Weights: 3-D distances.
        si_, hi_ = pts2[:, 0], pts2[:, 1]
        ds = si_[None, :] - si_[:, None]                                   # (i, j)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (si_[None, None, :] - si_[:, None, None]) / ds[:, :, None]  # (i, j, k)
            line = hi_[:, None, None] + t * (hi_[None, :, None] - hi_[:, None, None])
        between = (t > 1e-12) & (t < 1 - 1e-12)
        blocked = np.any(between & (hi_[None, None, :] < line - 1e-9), axis=2)
        ok = (ds > 0) & ~blocked
        W = np.where(ok, np.linalg.norm(X[None, :, :] - X[:, None, :], axis=2) + 1e-12, 0.0)
        dist, pred = dijkstra(csr_matrix(W), directed=True, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return state
        chain = [1]
        while chain[-1] != 0:
            chain.append(pred[chain[-1]])
        chain = chain[::-1]
        path = X[chain]
        state.path = path
        state.length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
        inner = chain[1:-1]
        idx = cand[nodes[np.array(inner, int)] - 2] if inner else np.zeros(0, int)
        state.contact_index = idx
        state.contact_points = points[idx] if len(idx) else np.zeros((0, 3))
        state.contact_links = [link_names[point_link[i]] for i in idx]
        normals = []
        for k in range(1, len(path) - 1):
            u = path[k - 1] - path[k]
            v = path[k + 1] - path[k]
            nrm = u / np.linalg.norm(u) + v / np.linalg.norm(v)  # band pulls the robot this way
            normals.append(nrm / max(np.linalg.norm(nrm), 1e-12))
        state.contact_normals = np.array(normals).reshape(-1, 3)
        d = -state.contact_normals.sum(axis=0)
        state.deformation = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else d
        if self.stiffness > 0:
            state.tension = self.stiffness * max(0.0, state.length - self.free_length)
            state.load = state.tension * planar_turning(np.column_stack([(path - self.b0) @ self.e_s,
                                                                         (path - self.b0) @ self.e_h]))
        return state


def planar_turning(path2) -> float:
    """``sum_k |u_k + v_k|`` over the interior vertices of a 2-D polyline (u_k, v_k: unit vectors
    from vertex k to its neighbours); times the tension, the string's total force on what it
    wraps. Coincident vertices (the same point at two depths) add nothing."""
    seg = np.diff(np.asarray(path2, float), axis=0)
    n = np.linalg.norm(seg, axis=1)
    seg = seg[n > 1e-9] / n[n > 1e-9, None]
    if len(seg) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(seg[1:] - seg[:-1], axis=1)))
