"""Reach planner: goal configurations per mode (IK, goal optimisation), contact-aware BiTRRT,
post-processing and timing. ROS-free; the action server only wraps :meth:`ReachPlanner.plan`.
"""
from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from ompl import base as ob

from contact_aware_common.robot_model import RobotModel
from contact_aware_common.config import RobotConfig, SceneConfig

from .bitrrt import BiTRRTParams, ContactAwareBiTRRT, state_distance
from .goal_optimization import optimize_goal
from .ompl_objects import BandDeformationObjective, band_aware_space_information
from .ik import IKSolver, pose_se3
from .planning_scene import PlanningScene
from .postprocess import (densify, impact_speed, shortcut, speed_limited_timing, time_parameterize,
                          transition_speed)
from contact_aware_common.band_model import NO_CONTACT
from .validity import MODES, StateEvaluator

ANY = 255
# the seed step between a mode's searches after a refused path
RETRY_SEED_STRIDE = 7919
# s of a mode's share kept for the timing of its checked path (``_plan_mode``): the search, the
# shortcutting and the final check end this long before the share does; the timing's own
# checks end at half of it, the rest of the path is then timed from the kinematics alone
POST_RESERVE = 0.2
SUCCESS, INVALID_GOAL, NO_IK, NO_PATH, TIMEOUT, CANCELED = 0, 1, 2, 3, 4, 5


@dataclass
class PlanRequest:
    position: np.ndarray | None = None        # end-effector target (base frame)
    orientation: np.ndarray | None = None     # quaternion x, y, z, w
    joint_goal: np.ndarray | None = None
    mode: int = ANY
    time_limit: float = 10.0
    optimize_goal: bool = True
    seed: int = 0


@dataclass
class PlanResult:
    code: int
    message: str
    mode: int = 0
    sides: tuple = ()                      # per band: ABOVE (1) or BELOW (2)
    path: list = field(default_factory=list)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    max_band_stretch: float = 0.0
    path_cost: float = 0.0
    planning_time: float = 0.0
    goal_cost_raw: float = math.nan        # band deformation of the raw IK goal
    goal_cost: float = math.nan            # after goal optimisation
    iterations: int = 0
    tree_size: int = 0
    refused_paths: int = 0                 # paths of the mode the final check refused first


class _LastStates:
    """``f(q)`` of the last two joint vectors asked (the timing asks each piece's end again as
    the next piece's start)."""

    def __init__(self, f):
        self.f, self.kept = f, {}

    def __call__(self, q):
        key = np.asarray(q, float).tobytes()
        if key not in self.kept:
            if len(self.kept) >= 2:
                self.kept.pop(next(iter(self.kept)))
            self.kept[key] = self.f(q)
        return self.kept[key]


class ReachPlanner:
    def __init__(self, robot: RobotConfig, scene: SceneConfig, params: BiTRRTParams | None = None,
                 velocity_scale=0.5, collision_margin=0.005, impact_distance=(0.06, 0.06, 0.01),
                 impact_force=10.0, impact_impedance=1100.0, transition_reaction_time=0.003,
                 band_force_limit=math.inf):
        """``impact_distance``: how far (m, along the cabinet's x, y, z) the real cabinet's
        surfaces may lie from the nominal ones (its pose uncertainty: a 3 cm error in x and y
        plus 0.05 rad of yaw at the 0.52 m reach of the cabinet's corners is 5.6 cm
        horizontally, and none vertically; 1 cm is kept there for the approach). Robot points
        inside the nominal boxes grown by it move at most
        ``impact_speed(impact_force, impact_impedance)`` (``postprocess.impact_speed``); all
        zeros turn the slow-down off.

        ``transition_reaction_time``: where the band model predicts that the set of links a
        band touches changes, the links that gain or lose the band move at most
        ``transition_speed(impact_force, k, transition_reaction_time)`` with ``k`` the stiffest
        band of the scene (``postprocess.transition_speed``); 0 turns it off.

        ``band_force_limit`` (N): no state of a plan has a band pressing the robot harder than
        this in the band model (``validity.StateEvaluator``); the planner node sets it to the
        controller's force limit; ``math.inf`` turns it off."""
        self.robot, self.scene = robot, scene
        self.pscene = PlanningScene(robot, scene, collision_margin=collision_margin)
        self.ev = StateEvaluator(robot, scene, self.pscene, band_force_limit=band_force_limit)
        self.impact_distance = np.broadcast_to(np.asarray(impact_distance, float), (3,)).copy()
        self.v_impact = impact_speed(impact_force, impact_impedance)
        k_band = max((b.stiffness for b in scene.bands), default=0.0)
        self.v_transition = (transition_speed(impact_force, k_band, transition_reaction_time)
                             if transition_reaction_time > 0 and k_band > 0 else 0.0)
        self.goal_rejections, self.least_rejected_load = Counter(), math.inf
        self.rm = RobotModel(robot)
        self.ik = IKSolver(self.rm, max_iter=300)
        self.params = params or BiTRRTParams()
        self.velocity_scale = velocity_scale
        space = ob.RealVectorStateSpace(robot.n)
        b = ob.RealVectorBounds(robot.n)
        for i in range(robot.n):
            b.setLow(i, float(robot.q_min[i]))
            b.setHigh(i, float(robot.q_max[i]))
        space.setBounds(b)
        self.space = space

    @classmethod
    def from_parameters(cls, robot: RobotConfig, scene: SceneConfig, get) -> "ReachPlanner":
        """The planner node's planner: ``get(name)`` is the value of a parameter of the planner's
        schema (params/planner.yaml: ``velocity_scale``, ``collision_margin``,
        ``impact_distance``, ``impact_force``, ``impact_impedance``,
        ``transition_reaction_time``, ``band_force_limit``, 0 for none)."""
        return cls(robot, scene, velocity_scale=float(get("velocity_scale")),
                   collision_margin=float(get("collision_margin")),
                   impact_distance=[float(v) for v in get("impact_distance")],
                   impact_force=float(get("impact_force")), impact_impedance=float(get("impact_impedance")),
                   transition_reaction_time=float(get("transition_reaction_time")),
                   band_force_limit=float(get("band_force_limit")) or math.inf)

    def near_displacement(self, qa, qb) -> float:
        """Largest displacement from qa to qb of the surface points of the robot geoms that may
        touch the real cabinet (that touch the nominal boxes grown by ``impact_distance``) at
        qa or qb (0 if none)."""
        geoms = np.union1d(self.pscene.geoms_touching_grown_cabinet(qa, self.impact_distance),
                           self.pscene.geoms_touching_grown_cabinet(qb, self.impact_distance))
        if geoms.size == 0:
            return 0.0
        near = self.pscene.points_of_geoms(geoms)
        Pa = self.pscene.surface_points(qa)
        Pb = self.pscene.surface_points(qb)
        return float(np.linalg.norm(Pb[near] - Pa[near], axis=1).max())

    def transition_displacement(self, band_states, qa, qb) -> float:
        """Largest displacement from qa to qb of the surface points of the links that gain or
        lose a band between qa and qb in the band model (0 if no band's link set changes).
        ``band_states(q)``: the band model's states at q (``StateEvaluator.band_states`` on the
        plan's sides)."""
        changed = set()
        for sa, sb in zip(band_states(qa), band_states(qb)):
            changed |= set(sa.contact_links) ^ set(sb.contact_links)
        if not changed:
            return 0.0
        idx = [self.pscene.link_names.index(l) for l in changed]
        pts = np.isin(self.pscene.point_link, idx)
        Pa = self.pscene.surface_points(qa)[pts]
        Pb = self.pscene.surface_points(qb)[pts]
        return float(np.linalg.norm(Pb - Pa, axis=1).max())

    def surface_displacement(self, qa, qb) -> float:
        """Largest displacement from qa to qb of any of the robot's surface points: the bound of
        the two above, from the kinematics alone."""
        return float(np.linalg.norm(self.pscene.surface_points(qb) - self.pscene.surface_points(qa), axis=1).max())

    # ------------------------------------------------------------------ goals
    def validate(self, q_start, req: PlanRequest) -> str:
        if not (np.all(np.isfinite(q_start)) and self.robot.within_limits(q_start, 1e-6)):
            return "start state is not finite or outside the joint limits"
        if req.joint_goal is not None and len(req.joint_goal):
            g = np.asarray(req.joint_goal, float)
            if g.shape != (self.robot.n,):
                return f"joint_goal has {g.size} values, expected {self.robot.n}"
            if not np.all(np.isfinite(g)):
                return "joint_goal contains NaN or inf"
            if not self.robot.within_limits(g):
                return "joint_goal is outside the joint limits"
        else:
            if req.position is None or req.orientation is None:
                return "no target pose and no joint goal"
            if not (np.all(np.isfinite(req.position)) and np.all(np.isfinite(req.orientation))):
                return "target pose contains NaN or inf"
            if abs(np.linalg.norm(req.orientation) - 1.0) > 1e-2:
                return "target orientation is not a unit quaternion"
        if req.mode not in MODES + (ANY,):
            return f"unknown mode {req.mode}"
        if not (math.isfinite(req.time_limit) and req.time_limit >= 0):
            return "time_limit must be finite and >= 0"
        return ""

    def _goal_in_mode(self, q, mode):
        """(band sides, evaluation) if q is a valid goal in ``mode``, else None; a rejected goal's
        reason is counted in ``goal_rejections`` (for the NO_PATH message)."""
        sides = self.ev.sides_for(q, mode)
        if sides is None:
            self.goal_rejections["crosses a band (no contact requested)"] += 1
            return None
        e = self.ev.evaluate(q, sides, no_contact=mode == NO_CONTACT)
        if not e.valid:
            load = max((b.load for b in e.bands), default=0.0)
            over = load > self.ev.band_force_limit
            self.goal_rejections[e.reason.split(" with ")[0] + " above the band force limit" if over
                                 else e.reason] += 1
            if over:
                self.least_rejected_load = min(self.least_rejected_load, load)
        return (sides, e) if e.valid else None

    def rejection_summary(self) -> str:
        """The reasons the last goal search rejected IK solutions, most frequent first."""
        parts = [f"{n} x {why}" for why, n in self.goal_rejections.most_common()]
        if math.isfinite(self.least_rejected_load):
            parts.append(f"the least band force among those is {self.least_rejected_load:.1f} N against the "
                         f"limit {self.ev.band_force_limit:.1f} N")
        return "; ".join(parts)

    def goal_candidates(self, q_start, req: PlanRequest, rng, max_goals=3):
        """{mode: (goal configurations best first, band sides, raw cost of the best IK goal,
        cost of the best optimised goal)}; and whether IK found any solution."""
        modes = MODES if req.mode == ANY else (req.mode,)
        self.goal_rejections, self.least_rejected_load = Counter(), math.inf
        if req.joint_goal is not None and len(req.joint_goal):
            g = np.asarray(req.joint_goal, float)
            out = {}
            for m in modes:
                found = self._goal_in_mode(g, m)
                if found is not None:
                    out[m] = ([g], found[0], found[1].cost, found[1].cost)
            return out, True
        target = pose_se3(req.position, req.orientation)
        # seeds: the start, home, and elbow-up postures of the arm's vertical plane
        seeds = [q_start, self.robot.home] + [
            np.clip(np.array([np.arctan2(req.position[1], req.position[0]), a, 0.0, b, 0.0, c, 0.785]),
                    self.robot.q_min, self.robot.q_max)
            for a, b, c in ((0.1, -2.0, 3.5), (0.3, -1.6, 3.2), (-0.3, -2.4, 3.6))]
        # an IK solution is kept when it clears the cabinet and is a valid goal in one of the
        # modes, so that refused solutions (a band over its force limit, a finger on a band) do
        # not use up the 8 kept ones while attempts are left
        # (each solution is evaluated once per mode, here; the loop below reuses it)
        n_ik, in_mode = [0], {}

        def acceptable(q):
            if self.ev.ps.in_collision(q):
                return False
            n_ik[0] += 1
            in_mode[q.tobytes()] = {m: self._goal_in_mode(q, m) for m in modes}
            return any(f is not None for f in in_mode[q.tobytes()].values())

        sols = self.ik.solutions(target, seeds, rng, attempts=60, max_solutions=8, accept=acceptable)
        out = {}
        for m in modes:
            by_sides = {}
            for q in sols:
                found = in_mode[q.tobytes()][m]
                if found is not None:
                    by_sides.setdefault(found[0], []).append((found[1].cost, q))
            if not by_sides:
                continue
            # the band sides with the least deformed goal; its goals, best first
            sides = min(by_sides, key=lambda k: min(c for c, _ in by_sides[k]))
            cands = sorted(by_sides[sides], key=lambda cq: cq[0])[:max_goals]
            raw = cands[0][0]
            goals = []
            for c, q in cands:
                if req.optimize_goal and c > 1e-6:
                    q, hist = optimize_goal(q, self.ev, self.rm, self.ik, target, sides)
                    c = hist[-1]
                goals.append((c, q))
            goals.sort(key=lambda cq: cq[0])
            out[m] = ([q for _, q in goals], sides, raw, goals[0][0])
        return out, n_ik[0] > 0

    # ------------------------------------------------------------------ planning
    def plan(self, q_start, req: PlanRequest, feedback=None, cancelled=lambda: False) -> PlanResult:
        """A contact-aware reach from ``q_start`` (rad) to ``req``: an end-effector ``position``
        (m, base frame) with ``orientation`` (quaternion x, y, z, w), or a ``joint_goal`` (rad);
        ``mode`` ANY, NO_CONTACT, ABOVE or BELOW (docs/method.md, M6); ``time_limit`` (s, wall
        time for all modes together); ``optimize_goal`` (M7); ``seed``.

        Steps: validation, IK goal candidates, null-space goal optimisation (M7), contact-aware
        BiTRRT per mode (M8), shortcutting, and timing within ``velocity_scale`` of the joint
        velocity limits, the impact-safe speed near the uncertain cabinet and the transition
        slow-down (``postprocess``). ``feedback(stage, iterations, tree_size, best_cost,
        elapsed)`` is called during planning; ``cancelled()`` is polled. Returns a PlanResult:
        code (SUCCESS, INVALID_GOAL, NO_IK, NO_PATH, TIMEOUT, CANCELED), message, mode, the
        timed path (times in s, positions in rad), the largest band stretch L / L_max, the
        path cost and the planning time (s)."""
        t0 = time.perf_counter()
        q_start = np.asarray(q_start, float)
        msg = self.validate(q_start, req)
        if msg:
            return PlanResult(INVALID_GOAL, msg)
        rng = np.random.default_rng(req.seed)
        if feedback:
            feedback("goal", 0, 0, math.nan, 0.0)
        goals, any_ik = self.goal_candidates(q_start, req, rng)
        if not any_ik:
            return PlanResult(NO_IK, "no inverse-kinematics solution for the target pose",
                              planning_time=time.perf_counter() - t0)
        if not goals:
            return PlanResult(NO_PATH, "no goal configuration is valid in the requested mode(s): "
                              + (self.rejection_summary() or "no IK solution clears the cabinet"),
                              planning_time=time.perf_counter() - t0)
        budget = req.time_limit if req.time_limit > 0 else 10.0
        deadline = t0 + budget
        results, rejected = [], []
        timed_out = ran_out = False
        for k, (mode, (q_goals, sides, raw, cost)) in enumerate(sorted(goals.items(), key=lambda kv: kv[1][3])):
            if cancelled():
                return PlanResult(CANCELED, "canceled", planning_time=time.perf_counter() - t0)
            e_start = self.ev.evaluate(q_start, sides, no_contact=mode == 0)
            if not e_start.valid:
                continue
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                timed_out = ran_out = True
                break
            share = remaining / (len(goals) - k)
            r = self._plan_mode(q_start, q_goals, mode, sides, share, req.seed, feedback, cancelled, t0)
            if cancelled() and r.code != SUCCESS:
                return PlanResult(CANCELED, "canceled", planning_time=time.perf_counter() - t0)
            if r.code != SUCCESS:  # TIMEOUT or NO_PATH: the message says which and why
                timed_out |= r.code == TIMEOUT
                rejected.append(r.message)
                continue
            r.goal_cost_raw, r.goal_cost = raw, cost
            results.append(r)
        if not results:
            code = TIMEOUT if timed_out else NO_PATH
            why = "; ".join(rejected + ([f"the time limit ({budget:.1f} s) ended before every mode was searched"] if ran_out else []))
            return PlanResult(code, why or "the start state is not valid in any requested mode",
                              planning_time=time.perf_counter() - t0)
        best = min(results, key=lambda r: r.path_cost)
        best.planning_time = time.perf_counter() - t0
        return best

    def _search(self, si, checker, motion, q_start, q_goals, mode, seed, end, feedback, cancelled, t0):
        """The contact-aware BiTRRT (M8) from ``q_start`` to the goal configurations until
        ``end`` (``time.perf_counter`` time). Returns the path (a list of arrays; None without
        an exact solution) and the planner."""
        pdef = ob.ProblemDefinition(si)
        pdef.setOptimizationObjective(BandDeformationObjective(si, checker))
        s = si.allocState()
        for i in range(self.robot.n):
            s[i] = float(q_start[i])
        pdef.addStartState(s)
        goal = ob.GoalStates(si)
        for q_goal in q_goals:
            g = si.allocState()
            for i in range(self.robot.n):
                g[i] = float(q_goal[i])
            goal.addState(g)
        pdef.setGoal(goal)

        def progress(it, size):
            if feedback:
                feedback(f"bitrrt mode {mode}", it, size, math.nan, time.perf_counter() - t0)

        planner = ContactAwareBiTRRT(si, checker, motion, mode, self.params, seed=seed, progress=progress)
        planner.setProblemDefinition(pdef)
        planner.setup()
        ptc = ob.PlannerTerminationCondition(lambda: cancelled() or time.perf_counter() > end)
        status = planner.solve(ptc)
        if str(status) != "Exact solution":
            return None, planner
        sol = pdef.getSolutionPath()
        path = [np.array([sol.getState(i)[j] for j in range(self.robot.n)]) for i in range(sol.getStateCount())]
        if feedback:
            feedback(f"post-processing mode {mode}", planner.iterations, sum(len(t) for t in planner.trees),
                     math.nan, time.perf_counter() - t0)
        return path, planner

    def _plan_mode(self, q_start, q_goals, mode, sides, time_budget, seed, feedback, cancelled, t0):
        """One mode's search, shortcut and final check within ``time_budget`` (s), then the
        timing. A path that fails the final check (``BandAwareMotionValidator.
        first_invalid_motion``: a band's length jumps between the search's checked states) does
        not end the mode: the search starts again, with the seed ``seed + RETRY_SEED_STRIDE * k``
        after k refused paths, while the mode's budget lasts. Returns a TIMEOUT PlanResult if
        no search found a path in time and none was refused, or if the budget ended before a
        path found was checked (the message tells the two apart); a NO_PATH PlanResult if every
        path found was refused, else the SUCCESS PlanResult."""
        si, checker, motion = band_aware_space_information(self.space, self.ev, sides, no_contact=mode == 0,
                                                           resolution=self.params.resolution)
        # the search, the shortcutting and the final check stop POST_RESERVE (at most a tenth of
        # the budget) before the end of the mode's budget; the timing and the stretch of the
        # checked path follow within it. Keeping a share of the budget for the check cost more
        # successes than the time it saved (README, "The planner node"), so a path found near
        # the end may go unchecked and the mode then times out.
        mode_end = time.perf_counter() + time_budget
        end = mode_end - min(POST_RESERVE, 0.1 * time_budget)
        refused = []
        while True:
            attempt_seed = seed + RETRY_SEED_STRIDE * len(refused)
            found, planner = self._search(si, checker, motion, q_start, q_goals, mode, attempt_seed, end,
                                          feedback, cancelled, t0)
            if found is None:
                break
            rng = np.random.default_rng(attempt_seed + 1)
            # a shortcut whose check is unfinished at the end of the share is not taken
            path = shortcut(found, lambda a, b: motion.check_within(a, b, end) or (False, math.inf),
                            lambda q: checker.evaluation(q).cost, rng, deadline=end)
            # the final path, checked also where a point far out of a band's plane may join it
            # (the search's gap); the search's own path if the shortcut one fails. The check
            # ends with the budget: a path left unchecked then is not returned (None)
            bad = motion.first_invalid_motion(path, deadline=end)
            if bad is not None and bad >= 0 and path is not found:
                path, bad = found, motion.first_invalid_motion(found, deadline=end)
            if bad is None:
                return PlanResult(TIMEOUT, f"mode {mode}: a path was found, but its final check did not "
                                  f"finish within the mode's share of the time limit ({time_budget:.1f} s)"
                                  + (f", after {len(refused)} refused" if refused else ""))
            if bad < 0:
                break
            refused.append(f"motion {bad} of search {len(refused) + 1}")
            if cancelled() or time.perf_counter() >= end:
                break
        if found is None or bad >= 0:
            if not refused:
                return PlanResult(TIMEOUT, f"mode {mode}: no path found within the mode's share of the "
                                  f"time limit ({time_budget:.1f} s)")
            return PlanResult(NO_PATH, f"mode {mode}: every path found fails the final check ("
                              + ", ".join(refused) + "; a band's length jumps between the search's "
                              "checked states)")
        times, pos, vel = time_parameterize(path, self.robot.dq_max, self.velocity_scale)
        limits = []
        if np.any(self.impact_distance > 0):
            limits.append((self.near_displacement, self.v_impact))
        if self.v_transition > 0:
            bands = _LastStates(lambda q: self.ev.band_states(q, sides))
            limits.append((lambda a, b: self.transition_displacement(bands, a, b), self.v_transition))
        if limits:
            # halfway through the reserve the timing's checks end: the pieces left are timed from
            # the kinematics alone, as if every point could meet the cabinet or a band's
            # transition (slower, never faster)
            times, pos, vel = speed_limited_timing(times, pos, limits, deadline=0.5 * (end + mode_end),
                                                   bound=self.surface_displacement)
        stretch, cost = 0.0, 0.0
        for a, b in zip(path[:-1], path[1:]):
            ea, eb = checker.evaluation(a), checker.evaluation(b)
            cost += state_distance(a, ea.lengths, mode, b, eb.lengths, mode, self.params.lambda_b)
        for q in densify(path, self.params.resolution):
            stretch = max(stretch, checker.evaluation(q).max_stretch)
        return PlanResult(SUCCESS, f"planned in mode {mode}", mode=mode, sides=sides, path=path, times=times,
                          positions=pos, velocities=vel, max_band_stretch=stretch, path_cost=cost,
                          iterations=planner.iterations, tree_size=sum(len(t) for t in planner.trees),
                          refused_paths=len(refused))
