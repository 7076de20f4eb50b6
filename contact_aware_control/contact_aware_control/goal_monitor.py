"""Goal monitor (ROS-free): when an ExecuteTrajectory goal ends, and with which outcome.

The controller node feeds it every tick's state and :class:`~.controller.TickOutput`; it knows
nothing of actions. It reads two of the core's clocks: the trajectory's time
(``ControllerCore.trajectory_time``: the trajectory is over when it reaches the duration) and
the goal's time (``ControllerCore.goal_time``), which stands still while the controller holds
for its inputs, so a hold neither counts as lack of progress nor runs out the settle time,
while the trajectory's clock standing at a force bound or running back does count. The
outcomes, checked in this order every tick:

* ``QP_FAILED``: the control law failed (and the controller held) on ``max_qp_failures``
  consecutive ticks (50: 50 ms at 1 kHz). A failed tick holds at the measured state, as safe
  as the hold for inputs below, so the goal ends only when the law keeps failing: several new
  contacts that start rigid (the estimator's first stiffness comes after its ``interval`` of
  10 ticks of motion along them) can leave the QP ill-conditioned for a few tens of ticks, and
  with 5 a torque-sensing trial (variant 46) ended when 4-5 rigid band contacts appeared at
  once, two of them on one link (proxsuite out of iterations; replayed from the bag, the QP
  solved again 15 ms later, once the first finite estimates came). On a failed tick the
  trajectory's clock stands (the reference waits for the held arm) and the goal's runs on;
* ``FAULT``: the controller held for its inputs (no contact information, stale or rejected
  contacts, a stale joint state) for ``hold_timeout`` s in a row. With no publisher of the
  contact estimates, the goal ends so, saying why, instead of waiting for a settle time;
* ``SUCCESS``: the trajectory's time is over, every joint is within ``goal_tolerance`` (rad)
  of the goal and, when the monitor is given the end effector's distance (``ee_distance``), the
  end effector is within ``position_tolerance`` (m) of where it is at the goal configuration,
  with no measured contact force above ``force_tolerance`` x f_max during the goal;
  ``FORCE_LIMIT_EXCEEDED`` instead when one was above (the run was not safe);
* ``STUCK``: no progress (neither did the largest joint error fall by 1e-4 rad nor did the
  trajectory's time pass its furthest point by 1e-4 s) for ``stuck_time`` s of goal time while
  a contact force is at 0.9 f_max or more, or while the core's trajectory clock waits at a
  contact's bound or runs back (``TickOutput.clock_rate <= 0``: a finger at its 2 N bound
  would otherwise hold the trajectory for ever); or the goal not reached ``settle_timeout`` s of
  goal time after the trajectory's end. The position check is there because the joint
  tolerance alone let a goal end at 10.3 mm from the goal (a largest joint error of 0.0099
  rad, several joints erring the same way) against the demo's 1 cm: the monitor then
  reported a success that the demo's own check refused. The trajectory's time counts as progress (on ticks
  that are not at a bound themselves, so a reference that runs on into a blocked arm, as the
  baselines' does, earns none) because a path may lead around a band with no joint nearer its
  goal for more than ``stuck_time``: one tick of a clock standing at a finger's first touch
  then ended a trial's goal STUCK.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class MonitorConfig:
    goal_tolerance: float = 0.01     # rad, largest joint error at the goal
    position_tolerance: float = 0.005  # m, end effector from its pose at the goal configuration
    force_tolerance: float = 1.1     # a measured force above this x f_max is a violation
    stuck_time: float = 1.0          # s without progress at the force limit
    settle_timeout: float = 5.0      # s after the trajectory's end
    max_qp_failures: int = 50        # consecutive ticks (module docstring)
    hold_timeout: float = 5.0        # s held for the inputs in a row

    def __post_init__(self):
        for name in ("goal_tolerance", "position_tolerance", "stuck_time", "settle_timeout", "hold_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not (math.isfinite(self.force_tolerance) and self.force_tolerance >= 1.0):
            raise ValueError(f"force_tolerance must be >= 1, got {self.force_tolerance}")
        if self.max_qp_failures < 1:
            raise ValueError(f"max_qp_failures must be >= 1, got {self.max_qp_failures}")


@dataclass
class Outcome:
    code: str            # SUCCESS, FORCE_LIMIT_EXCEEDED, STUCK, QP_FAILED or FAULT
    message: str
    final_error: float   # rad, largest joint error
    max_contact_force: float
    limit_violated: bool
    qp_failures: int
    duration: float      # s of the tick clock from start to end
    position_error: float = math.nan  # m, end effector from the goal's (nan: not measured)


def ee_distance_to(model, q_goal) -> Callable[[np.ndarray], float]:
    """``ee_distance`` for a :class:`GoalMonitor`: the end effector's distance (m) at ``q``
    from its position at ``q_goal``, by a ``RobotModel``'s forward kinematics."""
    target = model.ee_position(q_goal)
    return lambda q: float(np.linalg.norm(model.ee_position(q) - target))


class GoalMonitor:
    """One goal: its trajectory's goal ``q_goal``, force limit ``f_max`` and tolerance.

    ``ee_distance(q)`` (m), if given, is the end effector's distance at ``q`` from its position
    at ``q_goal``; it is called only on ticks where the joints are within tolerance at the
    trajectory's end, so its forward kinematics costs nothing on the other ticks."""

    def __init__(self, q_goal, duration: float, f_max: float, q_start, t_start: float,
                 config: MonitorConfig = MonitorConfig(), goal_tolerance: float | None = None,
                 ee_distance: Callable[[np.ndarray], float] | None = None):
        self.q_goal = np.asarray(q_goal, float)
        self.duration = float(duration)
        self.f_max = float(f_max)
        self.cfg = config
        self.tol = float(goal_tolerance) if goal_tolerance else config.goal_tolerance
        self.t_start = float(t_start)
        self.dist0 = max(float(np.linalg.norm(self.q_goal - np.asarray(q_start, float))), 1e-9)
        self.max_force = 0.0
        self.qp_failures = 0      # ticks the law failed and held
        self.qp_fail_run = 0      # of them in a row now
        self.best_err = math.inf
        self.best_s = 0.0         # goal time of the last progress
        self.furthest_s = 0.0     # the furthest trajectory time reached
        self.end_s: float | None = None  # goal time at which the trajectory's time was over
        self.held_since: float | None = None  # tick time the current input hold began
        self.progress = 0.0
        self.tracking_error = 0.0
        self.ee_distance = ee_distance
        self.position_error = math.nan  # m, at the last check

    def end(self, code: str, message: str, err: float, t: float) -> Outcome:
        return Outcome(code, message, float(err), float(self.max_force),
                       bool(self.max_force > self.cfg.force_tolerance * self.f_max), int(self.qp_failures),
                       float(t - self.t_start), float(self.position_error))

    def _at_goal(self, q, err: float) -> bool:
        if err > self.tol:
            return False
        if self.ee_distance is None:
            return True
        self.position_error = float(self.ee_distance(q))
        return self.position_error <= self.cfg.position_tolerance

    def step(self, t: float, s: float, q, out, hold_reason: str = "",
             elapsed: float | None = None) -> Outcome | None:
        """One tick at tick time ``t``, trajectory time ``s`` and goal time ``elapsed`` (None:
        ``s``, for a clock that never stands at a bound); ``out`` is the core's TickOutput,
        ``hold_reason`` why the node made the core hold for its inputs ('' for none). Returns
        the goal's outcome when it ends, else None."""
        e = s if elapsed is None else float(elapsed)
        q = np.asarray(q, float)
        force = max(out.contact_forces, default=0.0)
        self.max_force = max(self.max_force, force)
        err = float(np.abs(q - self.q_goal).max())
        self.progress = float(np.clip(1.0 - np.linalg.norm(q - self.q_goal) / self.dist0, 0.0, 1.0))
        self.tracking_error = float(np.linalg.norm(out.q_ref - q))
        if out.law_failed(hold_reason):
            self.qp_failures += 1
            self.qp_fail_run += 1
        else:
            self.qp_fail_run = 0
        if self.qp_fail_run >= self.cfg.max_qp_failures:
            return self.end("QP_FAILED", f"the control law failed on {self.qp_fail_run} consecutive ticks "
                                         f"({out.reason}); holding", err, t)
        if hold_reason:
            self.held_since = t if self.held_since is None else self.held_since
            if t - self.held_since >= self.cfg.hold_timeout:
                return self.end("FAULT", f"held for {t - self.held_since:.1f} s for lack of valid inputs: "
                                         f"{hold_reason}", err, t)
        else:
            self.held_since = None
        if err < self.best_err - 1e-4:
            self.best_err, self.best_s = err, e
        at_bound = force >= 0.9 * self.f_max or out.clock_rate <= 0.0
        if s > self.furthest_s + 1e-4:
            self.furthest_s = s
            if not at_bound:  # the reference passed its furthest point, free: progress too
                self.best_s = max(self.best_s, e)
        if s >= self.duration and self.end_s is None:
            self.end_s = e
        if s >= self.duration and self._at_goal(q, err):
            if self.max_force > self.cfg.force_tolerance * self.f_max:
                return self.end("FORCE_LIMIT_EXCEEDED",
                                f"reached the goal, but a measured contact force reached {self.max_force:.1f} N, "
                                f"above {self.cfg.force_tolerance:g} x f_max = "
                                f"{self.cfg.force_tolerance * self.f_max:.1f} N", err, t)
            return self.end("SUCCESS", f"reached the goal{self._position_note(' (', ')')}", err, t)
        if at_bound and e - self.best_s > self.cfg.stuck_time:
            return self.end("STUCK", f"no progress for {self.cfg.stuck_time:.1f} s with a contact force at "
                                     "the limit", err, t)
        if self.end_s is not None and e > self.end_s + self.cfg.settle_timeout:
            return self.end("STUCK", f"goal not reached {self.cfg.settle_timeout:.1f} s after the trajectory end "
                                     f"(error {err:.4f} rad{self._position_note(', ', '')})", err, t)
        return None

    def _position_note(self, before: str, after: str) -> str:
        if math.isnan(self.position_error):
            return ""
        return f"{before}end effector {1000 * self.position_error:.1f} mm from its goal{after}"
