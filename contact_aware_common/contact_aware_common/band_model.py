"""Simplified elastic-band model (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

A band ``(b0, b1, d_b, L)`` in interaction mode ``sigma`` (1: the robot is above the band, which
wraps under it; 2: below, the band wraps over it). Only the part of the robot that has crossed
the band's rest plane (the vertical plane through b0 and b1) and lies within the band's span can
deform it. ``L`` is the length of the shortest path from b0 to b1 that does not penetrate the
robot surface on the mode's side.

The robot surface is the set of collision-mesh vertices (``PlanningScene``), offset by the band
radius. In the band plane (coordinate ``s`` along b0->b1, ``h`` up), the taut band is the lower
(mode 1) or upper (mode 2) boundary of the convex hull of the anchors and the crossing points.
On the graph of the surface points whose edges join two points when no surface point lies on
the wrong side of the segment between them (weights: 3-D distances), the shortest path from b0
to b1 is that boundary itself, as no other edges lead from anchor to anchor (``lower_chain``,
gift wrapping from b0).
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

import math
from dataclasses import dataclass, field

import numpy as np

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
    plane_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (K, 2) the path's (s, h)
    # the surface points it was evaluated on (N x 3) and their signed distance from the rest
    # plane (N, < 0: crossed): what ``clearance_within`` reads (None outside the modes)
    surface: tuple | None = None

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
        self._n0 = float(self.b0 @ self.e_n)
        # the band's plane: a point's coordinates (s, h) in it are ``p @ _plane - _plane_origin``
        self._plane = np.column_stack([self.e_s, self.e_h])
        self._plane_origin = self.b0 @ self._plane
        self._rest_path = np.vstack([self.b0, self.b1])
        self._rest_path.flags.writeable = False
        self._rest_plane_path = np.array([[0.0, 0.0], [self.L0, 0.0]])
        self._rest_plane_path.flags.writeable = False

    def crossing_side(self, points) -> np.ndarray:
        """Signed distance of points from the rest plane (sign: side of e_n)."""
        return points @ self.e_n - self._n0

    def evaluate(self, points, point_link, link_names, mode, *, robot_side=-1.0) -> BandState:
        """``points``: robot surface (N x 3); ``robot_side``: sign of the robot base's side of
        the rest plane (points on the other side have crossed it)."""
        state = BandState(self.L0, self.L0, self.max_length, self._rest_path,
                          tension=self.stiffness * max(0.0, self.L0 - self.free_length),
                          plane_path=self._rest_plane_path)
        if mode not in (ABOVE, BELOW) or not len(points):
            return state
        dist = self.crossing_side(points) * robot_side   # < 0: crossed the rest plane
        state.surface = (points, dist)
        close = np.flatnonzero(dist < 0)
        if not close.size:
            return state
        s, h = self._plane_coordinates(points[close])
        sign = 1.0 if mode == ABOVE else -1.0           # robot above: band below the points
        # within the span, and cut by the straight band (the height above the band line,
        # offset by the radius, below 0)
        keep = np.flatnonzero((s > 0) & (s < self.L0) & ((h < self.radius) if sign > 0 else (h > -self.radius)))
        if not keep.size:
            return state
        s, h = s[keep], h[keep]
        # the taut band in the plane: the lower convex chain of the anchors and the candidates
        chain = lower_chain(s, sign * h - self.radius, self.L0)
        idx = close[keep[chain]]
        # its vertices: the anchors, and the surface points offset by the band radius (a few:
        # Python floats from here on), in 3-D and in the band plane (s, h)
        off = sign * self.radius * self.e_h
        path = [tuple(self.b0)] + [tuple(p) for p in (points[idx] - off).tolist()] + [tuple(self.b1)]
        path2 = [(0.0, 0.0)] + list(zip(s[chain].tolist(), (h[chain] - sign * self.radius).tolist())) + [(self.L0, 0.0)]
        length, normals = _polyline(path)
        state.path = np.array(path)
        state.plane_path = np.array(path2)
        state.length = length
        state.contact_index = idx
        state.contact_points = points[idx]
        state.contact_links = [link_names[point_link[i]] for i in idx]
        state.contact_normals = np.array(normals).reshape(-1, 3)   # the band pulls the robot this way
        d = [-sum(n[k] for n in normals) for k in range(3)]
        nd = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        state.deformation = np.array(d) / nd if nd > 0 else np.zeros(3)
        if self.stiffness > 0:
            state.tension = self.stiffness * max(0.0, state.length - self.free_length)
            state.load = state.tension * planar_turning(path2)
        return state

    def _gaps(self, points, state: BandState, mode, robot_side, upto):
        """(indices into ``points``, their ``s``, their gap to touching the band) of the points
        within the span and less than ``upto`` from the rest plane, where the gap is the larger
        of the distance to the plane (0 once crossed) and the height above the band's path in
        the band plane (0 once below it): ``evaluate``'s rule for touching. None if no point."""
        if mode not in (ABOVE, BELOW) or not len(points) or len(state.path) < 2:
            return None
        dist = self.crossing_side(points) * robot_side       # > 0: not crossed, to the plane
        return self._gaps_of(points, np.flatnonzero(dist < upto), dist, state, mode)

    def _plane_coordinates(self, points):
        """(s, h) of points in the band's plane."""
        sh = points @ self._plane - self._plane_origin
        return sh[:, 0], sh[:, 1]

    def _gaps_of(self, points, close, dist, state: BandState, mode):
        """``_gaps`` of the points ``close`` (indices into ``points``), given every point's
        signed distance from the plane ``dist``."""
        s, h = self._plane_coordinates(points[close])
        dist = dist[close]
        within = np.flatnonzero((s > 0) & (s < self.L0))
        if not within.size:
            return None
        close, s = close[within], s[within]
        sign = 1.0 if mode == ABOVE else -1.0
        hs = sign * h[within] - self.radius
        pp = state.plane_path                                      # s increasing
        above = hs - np.interp(s, pp[:, 0], sign * pp[:, 1])
        return close, s, np.maximum(np.maximum(dist[within], 0.0), np.maximum(above, 0.0))

    def clearance_within(self, indices, state: BandState, mode, *, upto) -> float:
        """``clearance`` of the surface points ``indices`` (ascending, into the points ``state``
        was evaluated on), from their distances to the plane that ``evaluate`` kept: the same
        figure with one projection fewer."""
        if mode not in (ABOVE, BELOW) or state.surface is None:
            return float(upto)
        points, dist = state.surface
        g = self._gaps_of(points, indices[dist[indices] < upto], dist, state, mode)
        return float(upto) if g is None else float(min(upto, np.min(g[2])))

    def clearance(self, points, state: BandState, mode, *, robot_side=-1.0, upto=np.inf) -> float:
        """m, how far the nearest of ``points`` (N x 3) is from touching the band of ``state``
        in ``mode``, or ``upto`` if that is less: a point touches when it has crossed the rest
        plane and lies within the span on the wrong side of the band's path in the band plane
        (``evaluate``'s rule), so its clearance is the larger of its distance to the plane (0
        once crossed) and its height above the path at its ``s`` (0 once below it). Points
        ``upto`` or more from the plane are not looked at further. inf outside the modes or the
        span (and ``upto`` when it is finite)."""
        g = self._gaps(points, state, mode, robot_side, upto)
        return float(upto) if g is None else float(min(upto, np.min(g[2])))

    def join_clearance(self, points, state: BandState, mode, *, robot_side=-1.0, detour=5e-3,
                       upto=np.inf) -> float:
        """m, how far the nearest of ``points`` (N x 3) whose joining the band's path would
        lengthen it by more than ``detour`` (m) is from touching the band of ``state`` in
        ``mode`` (``clearance``'s rule), or ``upto`` if that is less.

        The taut band is found in its rest plane and its length is taken in 3-D (``evaluate``),
        so a point far out of the plane that joins the path adds to the length at once: the
        detour ``|a - p| + |p - b| - |a - b|`` over the path's segment ``a b`` under it. Such a
        joining is a jump of the length, where a point near the plane adds about nothing. The
        motion validator bisects where this clearance is within reach of a step's motion."""
        g = self._gaps(points, state, mode, robot_side, upto)
        if g is None:
            return float(upto)
        near = g[2] < upto                                  # the detour only for these
        close, s, gap = g[0][near], g[1][near], g[2][near]
        if not close.size:
            return float(upto)
        ps = state.plane_path[:, 0]
        k = np.clip(np.searchsorted(ps, s) - 1, 0, len(ps) - 2)
        a, b = state.path[k], state.path[k + 1]
        sign = 1.0 if mode == ABOVE else -1.0
        p = points[close] - sign * self.radius * self.e_h   # where the path would meet it
        det = np.linalg.norm(a - p, axis=1) + np.linalg.norm(b - p, axis=1) - np.linalg.norm(b - a, axis=1)
        far = det > detour
        return float(min(upto, np.min(gap[far]))) if np.any(far) else float(upto)


def _polyline(path):
    """(length, unit normals) of a 3-D polyline given as tuples: the sum of its segments'
    lengths, and at each interior vertex the sum of the unit vectors to its two neighbours,
    normalised (the direction a string along it pulls the vertex)."""
    seg = [(b[0] - a[0], b[1] - a[1], b[2] - a[2]) for a, b in zip(path, path[1:])]
    norms = [math.sqrt(x * x + y * y + z * z) for x, y, z in seg]
    normals = []
    for (ax, ay, az), na, (bx, by, bz), nb in zip(seg, norms, seg[1:], norms[1:]):
        nx, ny, nz = bx / nb - ax / na, by / nb - ay / na, bz / nb - az / na
        nn = max(math.sqrt(nx ** 2 + ny ** 2 + nz ** 2), 1e-12)
        normals.append((nx / nn, ny / nn, nz / nn))
    return float(sum(norms)), normals


def lower_chain(s, h, length, tol=1e-9) -> np.ndarray:
    """The interior vertices of the lower convex chain from the anchor ``(0, 0)`` to the anchor
    ``(length, 0)`` over the points ``(s_i, h_i)`` (``0 < s_i < length``, ``h_i < 0``), as indices
    into them, left to right: the taut band in its plane, a string pulled straight under them.
    A point within ``tol`` (m) of a chord (above it, or under it by less) is not a vertex.

    Of the graph of the surface points (an edge where no point lies on the wrong side of the
    segment, Li et al.'s shortest path over the surface on the mode's side), these are the
    only edges from anchor to anchor: a point below a chord blocks it, so the shortest path is
    this chain, whatever the edges' 3-D lengths. It replaces Qhull and Dijkstra on that graph,
    which took 60 % of an evaluation (docs/results/benchmarks-history.md) for the same path.

    The lowest point ``m`` is a vertex, and the chain lies on or below the two chords anchor ->
    ``m`` -> anchor: a point more than ``tol`` above them is inside the triangle they make with
    the anchor line, so it is dropped first (one vectorised pass; of the 35-350 points a band
    cuts in the planner's states, 2-25 stay). The rest, sorted by ``s``, go through Andrew's
    monotone chain in Python floats: a vertex is popped while it lies on or above the chord
    from the one before it to the next point. Of points at one ``(s, h)`` (a surface point
    repeated at other depths of the band's plane) the first is the vertex."""
    s, h = np.asarray(s, float), np.asarray(h, float)
    if not s.size:
        return np.zeros(0, int)
    m = int(np.argmin(h))
    sm, hm = s[m], h[m]
    under = np.where(s < sm, hm / sm * s, hm / (length - sm) * (length - s))
    keep = np.flatnonzero(h <= under + tol)
    keep = keep[np.lexsort((h[keep], s[keep]))]
    chain = [(0.0, 0.0, -1)]
    for p in list(zip(s[keep].tolist(), h[keep].tolist(), keep.tolist())) + [(float(length), 0.0, -1)]:
        if p[0] == chain[-1][0]:   # at the same s as the last (not lower: sorted), as the same
            continue               # point at another depth: the first of them stays
        while len(chain) >= 2:
            o, a = chain[-2], chain[-1]
            if (a[1] - o[1]) * (p[0] - o[0]) >= (p[1] - o[1]) * (a[0] - o[0]) - tol * (p[0] - o[0]):
                chain.pop()
            else:
                break
        chain.append(p)
    return np.array([c[2] for c in chain[1:-1]], int)


def planar_turning(path2) -> float:
    """``sum_k |u_k + v_k|`` over the interior vertices of a 2-D polyline (u_k, v_k: unit vectors
    from vertex k to its neighbours); times the tension, the string's total force on what it
    wraps. Coincident vertices (the same point at two depths) add nothing. A band's path has a
    few vertices, so this runs on Python floats."""
    units = []
    prev = None
    for x, y in np.asarray(path2, float).tolist():
        if prev is not None:
            dx, dy = x - prev[0], y - prev[1]
            n = math.hypot(dx, dy)
            if n > 1e-9:
                units.append((dx / n, dy / n))
        prev = (x, y)
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(units, units[1:])))
