"""Joint trajectories for the controller: validation (clear errors) and interpolation in time."""
from __future__ import annotations

import bisect

import numpy as np


class TrajectoryError(ValueError):
    pass


class JointTrajectory:
    """Piecewise-linear interpolation of joint positions ``positions[i]`` at ``times[i]`` (s,
    from the start of execution); holds the last point after the end."""

    def __init__(self, times, positions):
        self.times = np.asarray(times, float)
        self.positions = np.asarray(positions, float)
        self._t_first, self._t_last = float(self.times[0]), float(self.times[-1])
        self._t = self.times.tolist()  # bisect on floats: a search per tick without numpy's call

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def __call__(self, t: float) -> np.ndarray:
        t = min(max(float(t), self._t_first), self._t_last)
        i = bisect.bisect_right(self._t, t) - 1
        if i >= len(self._t) - 1:
            return self.positions[-1].copy()
        t0, t1 = self._t[i], self._t[i + 1]
        a = (t - t0) / (t1 - t0)
        return (1 - a) * self.positions[i] + a * self.positions[i + 1]

    @property
    def goal(self) -> np.ndarray:
        return self.positions[-1].copy()


def validate_trajectory(joint_names, times, positions, robot, q_now=None, max_start_gap=0.1,
                        velocity_tolerance=1.05) -> JointTrajectory:
    """Check a trajectory against the robot; reorders joints into the robot's order.

    Rejects: wrong or duplicate joint names or count, empty trajectory, wrong point size,
    NaN/inf, non-increasing times, positions outside the joint limits, (given ``q_now``) a
    first point farther than ``max_start_gap`` rad from the current position, and a segment
    whose timing asks a joint for more than ``velocity_tolerance`` x its velocity limit (the
    controller would not honour that timing: its step bound caps the speed; the caller must
    time-parameterise within the limits). ``positions`` may be an (N, n) array."""
    names = list(joint_names)
    if len(names) != robot.n or len(set(names)) != len(names):
        raise TrajectoryError(f"trajectory has {len(names)} joint names, expected the {robot.n} joints {robot.joint_names}")
    unknown = [n for n in names if n not in robot.joint_names]
    if unknown:
        raise TrajectoryError(f"unknown joint names {unknown}; expected {robot.joint_names}")
    if len(positions) == 0:
        raise TrajectoryError("trajectory has no points")
    order = [names.index(n) for n in robot.joint_names]
    try:
        P = np.asarray(positions, float)
    except ValueError:
        P = None
    if P is None or P.ndim != 2 or P.shape[1] != robot.n:
        for k, p in enumerate(positions):
            if len(p) != robot.n:
                raise TrajectoryError(f"point {k} has {len(p)} positions, expected {robot.n}")
        raise TrajectoryError("trajectory positions are not a list of points")
    P = P[:, order]
    T = np.asarray(times, float)
    if T.shape != (len(P),):
        raise TrajectoryError(f"{T.size} times for {len(P)} points")
    if not np.all(np.isfinite(P)):
        raise TrajectoryError("trajectory positions contain NaN or inf")
    if not np.all(np.isfinite(T)):
        raise TrajectoryError("trajectory times contain NaN or inf")
    if T[0] < 0 or np.any(np.diff(T) <= 0):
        raise TrajectoryError("trajectory times must be >= 0 and strictly increasing")
    lo, hi = P < robot.q_min - 1e-9, P > robot.q_max + 1e-9
    if lo.any() or hi.any():
        k, j = np.argwhere(lo | hi)[0]
        raise TrajectoryError(
            f"point {k}: {robot.joint_names[j]} = {P[k, j]:.4f} rad is outside "
            f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}]")
    if q_now is not None and np.abs(P[0] - q_now).max() > max_start_gap and T[0] == 0:
        raise TrajectoryError(f"the first point is {np.abs(P[0] - q_now).max():.3f} rad from the current position")
    if T[0] > 0 and q_now is not None:
        # start from where the robot is
        T = np.concatenate([[0.0], T])
        P = np.vstack([q_now, P])
    if len(T) > 1:
        speed = np.abs(np.diff(P, axis=0)) / np.diff(T)[:, None]
        over = speed > velocity_tolerance * robot.dq_max
        if over.any():
            k, j = np.argwhere(over)[0]
            raise TrajectoryError(
                f"segment {k} asks {robot.joint_names[j]} for {speed[k, j]:.3f} rad/s, above its velocity "
                f"limit {robot.dq_max[j]:.3f} rad/s ({int(over.any(axis=1).sum())} segments too fast): "
                f"time-parameterise the trajectory within the limits")
    return JointTrajectory(T, P)
