"""Path post-processing and time parameterisation, ROS-free.

``shortcut``: random shortcuts between path states, accepted only when the straight motion is
valid at the checking resolution and its largest band deformation does not exceed that of the
part of the path it replaces (so validity is kept and band deformation is not raised).
``time_parameterize``: piecewise-linear timing where each segment lasts as long as its slowest
joint needs at ``velocity_scale`` times the joint velocity limit.
"""
from __future__ import annotations

import numpy as np


def densify(path, resolution):
    out = [np.asarray(path[0], float)]
    for a, b in zip(path[:-1], path[1:]):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
        out += [a + (b - a) * (i / k) for i in range(1, k + 1)]
    return out


def max_cost(qs, cost):
    return max(cost(q) for q in qs)


def shortcut(path, motion_valid, cost, rng, iterations=60):
    """``motion_valid(a, b) -> (ok, worst cost)``; ``cost(q)``: band deformation of a state."""
    path = [np.asarray(q, float) for q in path]
    for _ in range(iterations):
        if len(path) < 3:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        ok, worst = motion_valid(path[i], path[j])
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
    times, vels = [0.0], [np.zeros_like(path[0])]
    for a, b in zip(path[:-1], path[1:]):
        dt = max(min_segment, float(np.max(np.abs(b - a) / v)))
        times.append(times[-1] + dt)
        vels.append((b - a) / dt)
    vels[-1] = np.zeros_like(path[0])
    # interior velocities: average of the adjacent segments (bounded by both)
    for k in range(1, len(path) - 1):
        s1 = (path[k] - path[k - 1]) / (times[k] - times[k - 1])
        s2 = (path[k + 1] - path[k]) / (times[k + 1] - times[k])
        vels[k] = np.where(np.sign(s1) == np.sign(s2), 0.5 * (s1 + s2), 0.0)
    return np.array(times), np.array(path), np.array(vels)
