"""Null-space goal optimisation (Li, Zamora, Zheng, Coros, "Embracing Safe Contacts with Contact-aware Planning and Control"), ROS-free.

From an IK solution of the end-effector goal, move in the null space of the end-effector task to
lower the band deformation:

    min_dq  ||Ju dq - gamma dL||^2 + rho ||dq||^2   s.t.  Je dq = 0,  |dq| <= dq_max,  limits,

with the rows of ``Ju`` the band-length gradients ``dL_b/dq`` of the deformed bands and
``dL_b = -(L_b - |b1 - b0|)`` the wanted change; solved with proxsuite, iterated, each iterate
re-projected on the end-effector pose (IK from the iterate) and collision-checked; it stops when
the deformation no longer decreases.
"""
from __future__ import annotations

import numpy as np
import proxsuite

from contact_aware_common.band_model import BandState


def band_length_gradient(rm, st: BandState) -> np.ndarray:
    """dL/dq = sum_k u_k^T (J_{k+1} - J_k), u_k the unit direction of path segment k; the anchors
    do not move, the contact points move with their links (robot model updated at q)."""
    n = rm.n
    if len(st.path) <= 2:
        return np.zeros(n)
    J = [np.zeros((3, n))]
    for link, p in zip(st.contact_links, st.path[1:-1]):
        J.append(rm.point_jacobian(link, p))
    J.append(np.zeros((3, n)))
    g = np.zeros(n)
    for k in range(len(st.path) - 1):
        d = st.path[k + 1] - st.path[k]
        u = d / max(np.linalg.norm(d), 1e-12)
        g += u @ (J[k + 1] - J[k])
    return g


def optimize_goal(q0, evaluator, rm, ik, target, sides, *, iters=40, gamma=0.5, dq_max=0.05, rho=1e-3):
    """Returns (q, history of total deformation). ``q0`` must be valid with the bands on ``sides``."""
    q = np.asarray(q0, float).copy()
    ev = evaluator.evaluate(q, sides)
    hist = [ev.cost]
    if not ev.valid or ev.cost <= 1e-6:
        return q, hist
    robot = evaluator.robot
    n = robot.n
    solver = proxsuite.proxqp.dense.QP(n, 6, n)
    step = dq_max
    for _ in range(iters):
        rm.update(q)
        rows, want = [], []
        for bm, st in zip(evaluator.bands, ev.bands):
            if st.deformation_length > 1e-6:
                rows.append(band_length_gradient(rm, st))
                want.append(-gamma * st.deformation_length)
        if not rows:
            break
        G, w = np.array(rows), np.array(want)
        H = 2 * (G.T @ G + rho * np.eye(n))
        g = -2 * G.T @ w
        Je = rm.ee_jacobian()
        lo = np.maximum(-step, robot.q_min + 1e-3 - q)
        hi = np.minimum(step, robot.q_max - 1e-3 - q)
        solver.init(H, g, Je, np.zeros(6), np.eye(n), lo, hi)
        solver.solve()
        dq = solver.results.x
        if not np.all(np.isfinite(dq)) or np.linalg.norm(dq) < 1e-6:
            break
        q_try, ok = ik.solve_from(target, q + dq)
        if not ok:
            step *= 0.5
            continue
        e_try = evaluator.evaluate(q_try, sides)
        if e_try.valid and e_try.cost < ev.cost - 1e-6:
            q, ev = q_try, e_try
            hist.append(ev.cost)
            step = min(dq_max, step * 1.5)
        else:
            step *= 0.5
            if step < 1e-3:
                break
    return q, hist
