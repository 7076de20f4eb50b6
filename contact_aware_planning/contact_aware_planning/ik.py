"""Inverse kinematics of the end-effector pose (pinocchio), ROS-free.

Damped least squares on the 6-D pose error (``log6`` of the frame error, in the local frame),
joint limits enforced by clipping, restarted from seeds (the given one, then random ones from
a seeded generator) until a solution within tolerance is found. Deterministic for a seed, up to
rounding.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from contact_aware_common.robot_model import RobotModel


def pose_se3(position, quat_xyzw) -> pin.SE3:
    x, y, z, w = (float(v) for v in quat_xyzw)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(position, float))


class IKSolver:
    def __init__(self, model: RobotModel, *, damping=1e-4, max_iter=200, tol_pos=1e-4, tol_rot=1e-3,
                 margin=0.02):
        self.rm = model
        self.damping, self.max_iter = damping, max_iter
        self.tol_pos, self.tol_rot = tol_pos, tol_rot
        r = model.robot
        self.lo, self.hi = r.q_min + margin, r.q_max - margin

    def error(self, q, target: pin.SE3) -> np.ndarray:
        m, d = self.rm.model, self.rm.data
        pin.framesForwardKinematics(m, d, q)
        return self._error_at(target)

    def _error_at(self, target: pin.SE3) -> np.ndarray:
        """The pose error at the model's last kinematics update."""
        return pin.log6(self.rm.data.oMf[self.rm.ee_frame_id].actInv(target)).vector

    def solve_from(self, target: pin.SE3, q0) -> tuple[np.ndarray, bool]:
        m, d, f = self.rm.model, self.rm.data, self.rm.ee_frame_id
        damp = self.damping * np.eye(6)
        q = np.clip(np.asarray(q0, float), self.lo, self.hi)
        for _ in range(self.max_iter):
            # one kinematics pass gives the frame's pose and its Jacobian
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacement(m, d, f)
            e = self._error_at(target)
            if self._converged(e):
                return q, True
            J = pin.getFrameJacobian(m, d, f, pin.ReferenceFrame.LOCAL)
            dq = J.T @ np.linalg.solve(J @ J.T + damp, e)
            step = math.sqrt(float(dq @ dq))
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, self.lo, self.hi)
        return q, self._converged(self.error(q, target))

    def _converged(self, e) -> bool:
        p, r = e[:3].tolist(), e[3:].tolist()
        return math.hypot(*p) < self.tol_pos and math.hypot(*r) < self.tol_rot

    def solutions(self, target: pin.SE3, seeds, rng, attempts=40, accept=None, max_solutions=8):
        """Up to ``max_solutions`` distinct solutions (``accept(q)`` filters, e.g. collisions)."""
        out = []
        starts = [np.asarray(s, float) for s in seeds]
        for k in range(attempts):
            q0 = starts[k] if k < len(starts) else rng.uniform(self.lo, self.hi)
            q, ok = self.solve_from(target, q0)
            if ok and (accept is None or accept(q)) and all(np.abs(q - o).max() > 1e-2 for o in out):
                out.append(q)
                if len(out) >= max_solutions:
                    break
        return out
