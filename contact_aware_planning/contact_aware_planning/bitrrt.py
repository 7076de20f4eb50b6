"""Contact-aware BiTRRT as an OMPL planner (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

OMPL's Python bindings do not ship TRRT/BiTRRT, so this is a subclass of OMPL's Python
``Planner``, working on OMPL's state space, space information, problem definition and
``PathGeometric``. It samples robot states only and attaches to each node its band state
``q_b = f_b(q_r, sigma)`` (band lengths), with the distance

    d_s^2 = ||q_r1 - q_r2||^2 + lambda_b d_b^2,   d_b = ||L1 - L2|| if the modes agree or either
                                                   is 0 (no contact), +inf otherwise,

so states of different modes are never linked. The transition test of T-RRT (Jaillet et al.)
uses the band deformation as the state cost: moves that lower it are always accepted, uphill
moves with probability exp(-dc / (K T)); the temperature T rises after ``n_fail`` rejections and
falls after each accepted uphill move. Frontier control limits the share of refinement nodes
(new nodes closer than the step to their parent). The two trees (start, goal) grow alternately
and are connected greedily; the connection obeys the same tests. Deterministic for a seed, up to
rounding (README, "The planner": results of two processes can differ in the last bits).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .ompl_objects import BandAwareMotionValidator, BandAwareValidityChecker


def band_distance(L1, L2, mode1, mode2) -> float:
    if mode1 == mode2 or mode1 == 0 or mode2 == 0:
        return float(np.linalg.norm(np.asarray(L1) - np.asarray(L2)))
    return math.inf


def state_distance(q1, L1, m1, q2, L2, m2, lambda_b) -> float:
    db = band_distance(L1, L2, m1, m2)
    if not math.isfinite(db):
        return math.inf
    return math.sqrt(float(np.sum((np.asarray(q1) - np.asarray(q2)) ** 2)) + lambda_b * db * db)


@dataclass
class BiTRRTParams:
    step: float = 0.15              # max extension (rad, joint-space norm)
    resolution: float = 0.02        # motion validity checking resolution (rad)
    lambda_b: float = 4.0           # weight of the band distance
    k_constant: float = 0.02        # K of the transition test (m of band deformation)
    init_temperature: float = 1.0
    temp_change_factor: float = 2.0
    n_fail_max: int = 10
    frontier_ratio: float = 0.1     # max share of refinement (non-frontier) nodes
    goal_bias: float = 0.05
    connect_steps: int = 40


class _Tree:
    def __init__(self, n):
        self.Q = np.zeros((0, n))
        self.L = []
        self.cost = []
        self.mode = []
        self.parent = []

    def add(self, q, L, cost, mode, parent):
        self.Q = np.vstack([self.Q, q])
        self.L.append(np.asarray(L, float))
        self.cost.append(cost)
        self.mode.append(mode)
        self.parent.append(parent)
        return len(self.parent) - 1

    def nearest(self, q, L, mode, lambda_b):
        d2 = np.sum((self.Q - q) ** 2, axis=1)
        Ls = np.array(self.L)
        db2 = np.sum((Ls - L) ** 2, axis=1) if Ls.size else np.zeros(len(d2))
        ms = np.array(self.mode)
        compatible = (ms == mode) | (ms == 0) | (mode == 0)
        d = np.where(compatible, d2 + lambda_b * db2, np.inf)
        i = int(np.argmin(d))
        return i, math.sqrt(d[i]) if math.isfinite(d[i]) else math.inf

    def branch(self, i):
        out = []
        while i >= 0:
            out.append(self.Q[i])
            i = self.parent[i]
        return out

    def __len__(self):
        return len(self.parent)


class ContactAwareBiTRRT(ob.Planner):
    """The planner on OMPL's objects: the space information's band-aware validity checker and
    motion validator (``ompl_objects``) decide validity; the checker's evaluations give the band
    states and the costs."""

    def __init__(self, si, checker: BandAwareValidityChecker, motion: BandAwareMotionValidator, mode: int,
                 params: BiTRRTParams | None = None, seed: int = 0, progress=None):
        super().__init__(si, "ContactAwareBiTRRT")
        self.checker, self.motion, self.mode = checker, motion, int(mode)
        self.p = params or BiTRRTParams()
        self.rng = np.random.default_rng(seed)
        self.n = si.getStateDimension()
        space = si.getStateSpace()
        bounds = space.getBounds()
        self.lo = np.array([bounds.low[i] for i in range(self.n)])
        self.hi = np.array([bounds.high[i] for i in range(self.n)])
        self.progress = progress
        self.iterations = 0
        self.trees = None

    # ------------------------------------------------------------------ helpers
    def _node_mode(self, e):
        return self.mode if e.cost > 1e-9 else 0

    def _transition(self, c_near, c_new, state):
        if c_new <= c_near:
            return True
        dc = c_new - c_near
        if self.rng.random() < math.exp(-dc / (self.p.k_constant * state["T"])):
            state["T"] /= self.p.temp_change_factor ** (dc / max(state["c_range"], 1e-6))
            state["fails"] = 0
            return True
        if state["fails"] > self.p.n_fail_max:
            state["T"] *= self.p.temp_change_factor
            state["fails"] = 0
        else:
            state["fails"] += 1
        return False

    def _extend(self, tree, q_target, state, *, frontier=True):
        """One extension of ``tree`` toward q_target; returns (new index or None, reached)."""
        e_t = self.checker.evaluation(q_target)
        L_t = e_t.lengths if e_t.bands else np.zeros(len(self.checker.ev.bands))
        i, _ = tree.nearest(q_target, L_t, self._node_mode(e_t) if e_t.bands else 0, self.p.lambda_b)
        q_near = tree.Q[i]
        diff = q_target - q_near
        dist = float(np.linalg.norm(diff))
        if dist < 1e-9:
            return i, True
        reached = dist <= self.p.step
        q_new = q_target if reached else q_near + diff * (self.p.step / dist)
        refinement = dist < self.p.step
        if frontier and refinement and state["n_ref"] > self.p.frontier_ratio * max(state["n_front"], 1):
            return None, False
        ok, worst = self.motion.check(q_near, q_new)
        if not ok:
            return None, False
        e_new = self.checker.evaluation(q_new)
        if not self._transition(tree.cost[i], e_new.cost, state):
            return None, False
        state["c_range"] = max(state["c_range"], e_new.cost)
        j = tree.add(q_new, e_new.lengths, e_new.cost, self._node_mode(e_new), i)
        if refinement:
            state["n_ref"] += 1
        else:
            state["n_front"] += 1
        return j, reached

    def _connect(self, tree, q_target, state, ptc=lambda: False):
        """Extensions of ``tree`` toward q_target until it is reached (its index), an extension
        fails or the termination condition ``ptc`` holds (None): a connection of many steps
        takes tens of milliseconds, and the planner's time limit holds to one step."""
        for _ in range(self.p.connect_steps):
            if ptc():
                return None
            j, reached = self._extend(tree, q_target, state, frontier=False)
            if j is None:
                return None
            if reached:
                return j
        return None

    # ------------------------------------------------------------------ OMPL API
    def solve(self, ptc):
        pis = self.getPlannerInputStates()
        pdef = self.getProblemDefinition()
        si = self.getSpaceInformation()
        st = pis.nextStart()
        if st is None:
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        q_start = np.array([st[i] for i in range(self.n)])
        goal = pdef.getGoal()
        if hasattr(goal, "getStateCount"):
            gstates = [goal.getState(i) for i in range(goal.getStateCount())]
        else:
            gstates = [goal.getState()]
        e_s = self.checker.evaluation(q_start)
        if not e_s.valid:
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        ta, tb = _Tree(self.n), _Tree(self.n)
        ta.add(q_start, e_s.lengths, e_s.cost, self._node_mode(e_s), -1)
        costs = []
        for gs in gstates:  # every goal configuration is a root of the goal tree
            q_goal = np.array([gs[i] for i in range(self.n)])
            e_g = self.checker.evaluation(q_goal)
            if e_g.valid:
                tb.add(q_goal, e_g.lengths, e_g.cost, self._node_mode(e_g), -1)
                costs.append(e_g.cost)
        if not len(tb):
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL)
        self.trees = (ta, tb)
        states = [{"T": self.p.init_temperature, "fails": 0, "c_range": max([e_s.cost, 1e-3] + costs),
                   "n_ref": 0, "n_front": 0} for _ in range(2)]
        forward = True
        while not ptc():
            self.iterations += 1
            tree, other = (ta, tb) if forward else (tb, ta)
            s_tree, s_other = (states[0], states[1]) if forward else (states[1], states[0])
            if self.rng.random() < self.p.goal_bias:
                roots = [i for i, par in enumerate(other.parent) if par < 0]
                q_rand = other.Q[roots[int(self.rng.integers(len(roots)))]]
            else:
                q_rand = self.rng.uniform(self.lo, self.hi)
            j, _ = self._extend(tree, q_rand, s_tree)
            if j is not None:
                k = self._connect(other, tree.Q[j], s_other, ptc)
                if k is not None:
                    a, b = (j, k) if forward else (k, j)
                    qs = ta.branch(a)[::-1] + tb.branch(b)[1:]
                    path = og.PathGeometric(si)
                    for q in qs:
                        s = si.allocState()
                        for i in range(self.n):
                            s[i] = float(q[i])
                        path.append(s)
                    pdef.addSolutionPath(path)
                    return ob.PlannerStatus(True, False)
            forward = not forward
            if self.progress is not None and self.iterations % 10 == 0:
                self.progress(self.iterations, len(ta) + len(tb))
        return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)

    def clear(self):
        super().clear()
        self.trees = None
        self.checker.clear()
        self.iterations = 0
