"""Path post-processing and time parameterisation, ROS-free.

``shortcut``: random shortcuts between path states, accepted only when the straight motion is
valid at the checking resolution and its largest band deformation does not exceed that of the
part of the path it replaces (so validity is kept and band deformation is not raised).
``time_parameterize``: piecewise-linear timing where each segment lasts as long as its slowest
joint needs at ``velocity_scale`` times the joint velocity limit.
``speed_limited_timing``: slows the parts of a timed path where given robot points move too fast:
those within the cabinet's pose uncertainty of the nominal cabinet (``impact_safe_timing``, so
that an impact there stays below f_max) and those of links that gain or lose a band
(``transition_speed``), in one pass.
"""
from __future__ import annotations

import math
import time

import numpy as np


def densify(path, resolution):
    out = [np.asarray(path[0], float)]
    for a, b in zip(path[:-1], path[1:]):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
        out += [a + (b - a) * (i / k) for i in range(1, k + 1)]
    return out


def max_cost(qs, cost):
    return max(cost(q) for q in qs)


def shortcut(path, motion_valid, cost, rng, iterations=60, deadline=None):
    """``motion_valid(a, b) -> (ok, worst cost)``; ``cost(q)``: band deformation of a state.
    Stops after ``iterations`` tries, or at ``deadline`` (``time.perf_counter()`` s): every
    intermediate path is valid, so stopping early only shortens less. A motion tried before
    is not checked again: on the few states of a search's path the random pairs repeat (a
    third to a half of the tries in the planner benchmark), and a check is a function of its
    two states."""
    path = [np.asarray(q, float) for q in path]
    checked: dict[tuple[bytes, bytes], tuple] = {}
    for _ in range(iterations):
        if len(path) < 3 or (deadline is not None and time.perf_counter() > deadline):
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        key = (path[i].tobytes(), path[j].tobytes())
        if key not in checked:
            checked[key] = motion_valid(path[i], path[j])
        ok, worst = checked[key]
        if not ok:
            continue
        orig = max(max_cost(densify(path[k:k + 2], 0.04), cost) for k in range(i, j))
        if worst <= orig + 1e-9:
            path = path[:i + 1] + path[j:]
    return path


def time_parameterize(path, dq_max, velocity_scale=0.5, min_segment=0.05):
    """Returns (times, positions, velocities) within ``velocity_scale * dq_max``."""
    path = [np.asarray(q, float) for q in path]
    v = np.asarray(dq_max, float) * velocity_scale
    times = [0.0]
    for a, b in zip(path[:-1], path[1:]):
        times.append(times[-1] + max(min_segment, float(np.max(np.abs(b - a) / v))))
    times, path = np.array(times), np.array(path)
    return times, path, waypoint_velocities(times, path)


def waypoint_velocities(times, qs):
    """Velocity at each waypoint of a piecewise-linear path: zero at the ends and where a joint
    reverses, else the average of the adjacent segments' (between the two, so within both
    segments' speed bounds)."""
    vel = np.zeros_like(qs)
    for k in range(1, len(qs) - 1):
        s1 = (qs[k] - qs[k - 1]) / (times[k] - times[k - 1])
        s2 = (qs[k + 1] - qs[k]) / (times[k + 1] - times[k])
        vel[k] = np.where(np.sign(s1) == np.sign(s2), 0.5 * (s1 + s2), 0.0)
    return vel


def impact_speed(f_max: float, impact_impedance: float) -> float:
    """The speed at which a robot point may hit a rigid obstacle with a peak force of ``f_max``.

    The controller bounds a contact force from the first tick it sees the contact (the QP's
    force bound ``f' <= f_max``, the paper's contact-aware QP). What it cannot bound is the
    impact itself: within the first milliseconds the obstacle stops the point's momentum, and
    the peak is set by the speed along the normal and the stiffness and damping of the contact,
    not by the controller: ``F_peak = Z v``. For a point of effective mass ``m`` (along the
    normal, with the drives' reflected inertia) hitting a contact of stiffness ``k_c`` with no
    damping ``Z = sqrt(m k_c)``; for a critically damped contact of time constant ``t_c`` (the
    simulator's MuJoCo constraint, ``solref`` 0.01 s) ``Z ~ 2 m / t_c``. Hence

        v_impact = f_max / Z.

    ``Z`` is a property of the robot and the cell, found as the peak force of a slow impact
    divided by its speed. Measured in the simulator (the wrist driven into the bay ceiling of
    ``test/scenes/cabinet_low.yaml`` at 0.05-0.9 m/s under the contact-aware QP):
    ``F_peak / v`` = 1040-1140 N s/m, linear in ``v``; the planner's default is 1100 N s/m,
    which gives 9 mm/s at f_max 10 N and 14 mm/s at 15 N."""
    if not (f_max > 0 and impact_impedance > 0):
        raise ValueError("f_max and impact_impedance must be > 0")
    return f_max / impact_impedance


def transition_speed(f_max: float, band_stiffness: float, reaction_time=0.003, share=0.1) -> float:
    """The speed at which a robot point may move while the set of links a band touches changes.

    When a band slides onto a link (or the link first meets it) the new contact's force rises
    at ``K_n v``, with ``K_n`` the band's normal stiffness there. The controller bounds it from
    the first tick it sees the contact (a new contact starts rigid in the estimator), after the
    transport delay of the measurement, ``reaction_time`` (two to three ticks). Over that time
    the force may grow by ``share`` x f_max (the trials' tolerance is 10 %):
    ``K_n v reaction_time <= share f_max``. A string of axial stiffness ``k`` wrapped at a
    right angle has ``K_n`` up to ``2 k`` (``k (n.g)^2`` with ``|g| = sqrt(2)``) and up to
    ``4 k`` folded back; the bound takes ``4 k``:

        v_transition = share f_max / (4 k reaction_time).

    For f_max 10 N: 0.42 m/s at k = 200 N/m, 0.042 m/s at 2000 N/m."""
    if not (f_max > 0 and band_stiffness > 0 and reaction_time > 0 and share > 0):
        raise ValueError("f_max, band_stiffness, reaction_time and share must be > 0")
    return share * f_max / (4.0 * band_stiffness * reaction_time)


def speed_limited_timing(times, path, limits, resolution=0.01, deadline=None, bound=None):
    """Stretches the timing of a piecewise-linear path so that, for each ``(displacement, v)``
    of ``limits``, no robot point that ``displacement`` names moves faster than ``v`` (m/s).

    ``displacement(qa, qb)`` is the largest displacement (m) between ``qa`` and ``qb`` of the
    robot's surface points it concerns (0 when none). Each segment is checked in pieces of at
    most ``resolution`` rad, once for all limits; a segment that needs it is replaced by its
    pieces, each lasting at least the longest ``displacement / v``, so the slow-down is confined
    to where it applies.

    ``deadline`` (``time.perf_counter()`` s) and ``bound(qa, qb)``, the largest displacement of
    any robot point (m, cheap: no band or collision model): the pieces checked after the
    deadline are timed as if every point were named by every limit, ``bound / min(v)``. That is
    slower than needed where no limit applies, never faster than allowed, and keeps the
    planner's time limit (the band model of a transition costs a state evaluation per piece).
    Returns (times, positions, velocities) as ``time_parameterize`` does."""
    path = [np.asarray(q, float) for q in path]
    v_min = min((v for _, v in limits), default=math.inf)
    out_q, out_dt = [path[0]], []
    for k, (a, b) in enumerate(zip(path[:-1], path[1:])):
        dt = float(times[k + 1] - times[k])
        pieces = densify([a, b], resolution)
        need = []
        for p, r in zip(pieces[:-1], pieces[1:]):
            if bound is not None and deadline is not None and time.perf_counter() > deadline:
                need.append(bound(p, r) / v_min)
            else:
                need.append(max((disp(p, r) / v for disp, v in limits), default=0.0))
        share = dt / (len(pieces) - 1)
        if max(need) <= share + 1e-12:
            out_q.append(b)
            out_dt.append(dt)
            continue
        for r, t_need in zip(pieces[1:], need):
            out_q.append(r)
            out_dt.append(max(share, t_need))
    t = np.concatenate([[0.0], np.cumsum(out_dt)])
    qs = np.array(out_q)
    return t, qs, waypoint_velocities(t, qs)


def impact_safe_timing(times, path, near_displacement, v_impact, resolution=0.01):
    """``speed_limited_timing`` with the one limit of an uncertain obstacle: no robot point
    within its pose uncertainty (``near_displacement``, see ``ReachPlanner.near_displacement``)
    moves faster than ``v_impact`` (m/s)."""
    return speed_limited_timing(times, path, [(near_displacement, v_impact)], resolution)
