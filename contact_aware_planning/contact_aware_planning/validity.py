"""State validity and band state of a robot state in a mode (DESIGN.md section 1), ROS-free.

A state is valid when the robot does not collide with the nominal cabinet, every band is within
its length limit ``L <= L_max`` and only links of the allowed set touch a band. The band state
``q_b = f_b(q_r, sigma)`` is the list of band lengths; the state cost for the transition test is
the band deformation ``sum_b (L_b - |b1 - b0|)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from franka_sim_bridge.config import RobotConfig, SceneConfig

from .band_model import ABOVE, BELOW, NO_CONTACT, BandModel, BandState
from .planning_scene import PlanningScene

MODES = (NO_CONTACT, ABOVE, BELOW)


@dataclass
class Evaluation:
    valid: bool
    reason: str
    bands: list            # BandState per band
    cost: float            # total band deformation (m)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([b.length for b in self.bands])

    @property
    def max_stretch(self) -> float:
        return max((b.stretch for b in self.bands), default=0.0)


class StateEvaluator:
    def __init__(self, robot: RobotConfig, scene: SceneConfig, planning_scene: PlanningScene | None = None):
        self.robot, self.scene = robot, scene
        self.ps = planning_scene or PlanningScene(robot, scene)
        self.bands = []
        for b in scene.bands:
            b0, b1 = scene.band_anchors(b, with_error=False)
            self.bands.append(BandModel(b0, b1, b.max_length, b.radius))
        self.robot_side = [float(np.sign(bm.crossing_side(np.zeros((1, 3)))[0]) or -1.0) for bm in self.bands]
        self.allowed = set(robot.band_contact_links)
        self.evaluations = 0
        self.collision_checks = 0

    def band_states(self, q, mode) -> list[BandState]:
        P = self.ps.surface_points(q)
        return [bm.evaluate(P, self.ps.point_link, self.ps.link_names, mode, robot_side=side)
                for bm, side in zip(self.bands, self.robot_side)]

    def crosses_band(self, q) -> bool:
        """Does any part of the robot cross a band's line (so that mode 0 is impossible)?"""
        P = self.ps.surface_points(q)
        for bm, side in zip(self.bands, self.robot_side):
            up = bm.evaluate(P, self.ps.point_link, self.ps.link_names, ABOVE, robot_side=side)
            down = bm.evaluate(P, self.ps.point_link, self.ps.link_names, BELOW, robot_side=side)
            if up.length > bm.L0 + 1e-6 and down.length > bm.L0 + 1e-6:
                return True
        return False

    def evaluate(self, q, mode) -> Evaluation:
        self.evaluations += 1
        q = np.asarray(q, float)
        if not self.robot.within_limits(q):
            return Evaluation(False, "outside joint limits", [], np.inf)
        self.collision_checks += 1
        if self.ps.in_collision(q):
            return Evaluation(False, "collision with the cabinet", [], np.inf)
        if mode == NO_CONTACT:
            P = self.ps.surface_points(q)
            states = []
            for bm, side in zip(self.bands, self.robot_side):
                up = bm.evaluate(P, self.ps.point_link, self.ps.link_names, ABOVE, robot_side=side)
                down = bm.evaluate(P, self.ps.point_link, self.ps.link_names, BELOW, robot_side=side)
                st = up if up.length <= down.length else down
                if st.length > bm.L0 + 1e-6:
                    return Evaluation(False, "touches a band (mode 0 = no contact)", [], np.inf)
                states.append(st)
            return Evaluation(True, "", states, 0.0)
        states = self.band_states(q, mode)
        for b, st in zip(self.scene.bands, states):
            if st.length > st.max_length:
                return Evaluation(False, f"{b.name} stretched beyond L_max", states, np.inf)
            bad = set(st.contact_links) - self.allowed
            if bad:
                return Evaluation(False, f"{b.name} touches {sorted(bad)}", states, np.inf)
        return Evaluation(True, "", states, float(sum(st.deformation_length for st in states)))
