"""Joint-torque contact-force measurement, ROS-free: how a Franka without tactile skin measures
contact forces. Given candidate contacts (points and normals on links) and the external joint
torques, the normal forces solve the non-negative least squares

    min_f || Ju^T f - tau_ext ||^2   s.t.  f >= 0,     Ju = [n_i^T J(q, p_i)]_i

(scipy's NNLS, Lawson-Hanson active set).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import nnls


def measure_forces(Ju_rows: np.ndarray, tau_ext: np.ndarray) -> tuple[np.ndarray, float]:
    """``Ju_rows``: m x n reduced Jacobians; returns (f >= 0 (m,), residual norm)."""
    Ju_rows = np.atleast_2d(np.asarray(Ju_rows, float))
    tau = np.asarray(tau_ext, float)
    if Ju_rows.shape[0] == 0:
        return np.zeros(0), float(np.linalg.norm(tau))
    if not (np.all(np.isfinite(Ju_rows)) and np.all(np.isfinite(tau))):
        raise ValueError("non-finite Jacobian or torque")
    f, res = nnls(Ju_rows.T, tau)
    return f, float(res)
