"""State validity and band state of a robot state in a mode (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

A state is valid when the robot does not collide with the nominal cabinet, every band is within
its length limit ``L <= L_max``, only links of the allowed set touch a band, and (with a
``band_force_limit``) no band presses the robot harder than the controller's force limit: the
band's load ``T sum_k |u_k + v_k|`` (``band_model``) is at most ``band_force_limit``. With several
bands each has its own side (``sides``, ABOVE or BELOW); the plan's mode sigma decides the side of
the bands that the goal configuration crosses (``sides_for``). The band state
``q_b = f_b(q_r, sigma)`` is the list of band lengths; the state cost for the transition test is
the band deformation ``sum_b (L_b - |b1 - b0|)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from contact_aware_common.config import RobotConfig, SceneConfig

from contact_aware_common.band_model import ABOVE, BELOW, NO_CONTACT, BandModel, BandState
from .planning_scene import PlanningScene

MODES = (NO_CONTACT, ABOVE, BELOW)


@dataclass
class Evaluation:
    valid: bool
    reason: str
    bands: list            # BandState per band
    cost: float            # total band deformation (m)
    # () -> the restricted clearance of a valid state, called on the first reading of
    # ``restricted_clearance`` (about a third of the states a search evaluates never have it read:
    # the random targets, and the states of a motion refused before its continuity is checked)
    clearance_of: object = None
    _clearance: float | None = field(default=None, init=False, repr=False)
    _lengths: np.ndarray | None = field(default=None, init=False, repr=False)

    @property
    def restricted_clearance(self) -> float:
        """m, how far the surface points of the links outside the allowed set are from touching
        a band (the motion validator bisects a motion where it is small); inf without a
        ``clearance_of``. Computed once, when first read."""
        if self._clearance is None:
            self._clearance = float(self.clearance_of()) if self.clearance_of is not None else math.inf
            self.clearance_of = None
        return self._clearance

    @property
    def lengths(self) -> np.ndarray:
        """The band lengths L_b (m), one array (read-only) per evaluation."""
        if self._lengths is None:
            self._lengths = np.array([b.length for b in self.bands])
            self._lengths.flags.writeable = False
        return self._lengths

    @property
    def max_stretch(self) -> float:
        return max((b.stretch for b in self.bands), default=0.0)


class StateEvaluator:
    """Validity and cost of a robot state with its band states (docs/method.md, M6, M8).

    ``evaluate(q, sides)``: q in rad, ``sides`` the interaction mode of each band (0 none, 1
    above, 2 below). Valid when q is inside the joint limits, the robot clears the nominal
    cabinet by the planning scene's ``collision_margin`` (m), every band's length L (m, the
    shortest path from anchor to anchor over the robot's surface on its side) is at most L_max,
    only ``band_contact_links`` deform a band by more than ``graze`` (m), and every band's load
    (N, its force on the robot in the band model, from the scene's band stiffness and rest
    length) is at most ``band_force_limit``. The cost is the band deformation used by the
    BiTRRT's transition test.

    Why the load limit: the paper's validity is ``L <= L_max`` only, a length. A stiff or
    pretensioned band presses the robot far above ``f_max`` long before ``L_max``; the
    controller's force bound then holds the robot at ``f_max`` and the plan cannot be followed
    (the trials' runs that ended "no progress with a contact force at the limit" had a planned
    load of 1.2 to 17 times f_max; README, "The planner"). ``math.inf`` turns it off."""

    def __init__(self, robot: RobotConfig, scene: SceneConfig, planning_scene: PlanningScene | None = None,
                 band_force_limit: float = math.inf):
        if not band_force_limit > 0:
            raise ValueError(f"band_force_limit must be > 0 (inf: off), got {band_force_limit}")
        self.band_force_limit = float(band_force_limit)
        self.robot, self.scene = robot, scene
        self.ps = planning_scene or PlanningScene(robot, scene)
        self.bands = []
        for b in scene.bands:
            b0, b1 = scene.band_anchors(b, with_error=False)
            self.bands.append(BandModel(b0, b1, b.max_length, b.radius,
                                        stiffness=b.stiffness, free_length=b.rest_length))
        self.robot_side = [float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]) or -1.0) for bm in self.bands]
        self.allowed = set(robot.band_contact_links)
        # a band deformed by less than this (m) is grazed, not pressed: the allowed-link rule
        # applies above it (the model's resolution is the band radius)
        self.graze = 1e-3
        # the surface points of the links that may not touch a band (the fingers, the base)
        # (m) the motion validator compares it with twice a step's surface displacement, 2 cm and
        # less for its 0.02 rad steps: clearances beyond the horizon are reported as the horizon
        self.clearance_horizon = 0.05
        self.restricted_points = np.flatnonzero(~np.isin(np.array(self.ps.link_names)[self.ps.point_link],
                                                         list(self.allowed)))
        self.evaluations = 0
        self.collision_checks = 0

    def band_states(self, q, sides) -> list[BandState]:
        P = self.ps.surface_points(q)
        return [bm.evaluate(P, self.ps.point_link, self.ps.link_names, side, robot_side=rs)
                for bm, rs, side in zip(self.bands, self.robot_side, sides)]

    def sides_for(self, q_goal, mode):
        """Per-band interaction side for a plan in ``mode`` reaching ``q_goal``.

        A band that the goal configuration crosses on both sides (it deforms the band whichever
        way the band passes) takes the plan's mode: ABOVE (the robot above it, the band wraps
        under) or BELOW. A band the goal configuration can pass without touching keeps that
        side. ``None``: the mode is impossible at this goal (NO_CONTACT while a band is crossed)."""
        P = self.ps.surface_points(q_goal)
        sides = []
        for bm, rs in zip(self.bands, self.robot_side):
            up = bm.evaluate(P, self.ps.point_link, self.ps.link_names, ABOVE, robot_side=rs).length
            down = bm.evaluate(P, self.ps.point_link, self.ps.link_names, BELOW, robot_side=rs).length
            clear_up, clear_down = up <= bm.L0 + 1e-6, down <= bm.L0 + 1e-6
            if clear_up or clear_down:
                sides.append(ABOVE if clear_up and (not clear_down or mode != BELOW) else BELOW)
            elif mode == NO_CONTACT:
                return None
            else:
                sides.append(mode)
        return tuple(sides)

    def evaluate(self, q, sides, no_contact=False) -> Evaluation:
        """Validity of q with the bands on ``sides``; ``no_contact``: no band may be deformed."""
        self.evaluations += 1
        q = np.asarray(q, float)
        if not self.robot.within_limits(q):
            return Evaluation(False, "outside joint limits", [], np.inf)
        self.collision_checks += 1
        if self.ps.in_collision(q):
            return Evaluation(False, "collision with the cabinet", [], np.inf)
        states = self.band_states(q, sides)
        for b, st in zip(self.scene.bands, states):
            if no_contact and st.deformation_length > 1e-6:
                return Evaluation(False, f"touches {b.name} (no contact requested)", states, np.inf)
            if st.length > st.max_length:
                return Evaluation(False, f"{b.name} stretched beyond L_max", states, np.inf)
            bad = set(st.contact_links) - self.allowed
            if bad and st.deformation_length > self.graze:
                return Evaluation(False, f"{b.name} touches {sorted(bad)}", states, np.inf)
            if st.load > self.band_force_limit:
                return Evaluation(False, f"{b.name} presses the robot with {st.load:.1f} N, above the "
                                  f"band force limit {self.band_force_limit:.1f} N", states, np.inf)
        return Evaluation(True, "", states, float(sum(st.deformation_length for st in states)),
                          lambda: self.restricted_clearance(q, states, sides))

    def restricted_clearance(self, q, states, sides) -> float:
        """m, how far the surface points of the links outside the allowed set are from touching a
        band at q (``BandModel.clearance``), at most ``clearance_horizon``."""
        if not self.restricted_points.size or not states:
            return math.inf
        return min(bm.clearance_within(self.restricted_points, st, side, upto=self.clearance_horizon)
                   for bm, st, side in zip(self.bands, states, sides))
