"""Trajectory validation: every defect is an error with a message."""
import numpy as np
import pytest

from contact_aware_control.trajectory import TrajectoryError, validate_trajectory
from contact_aware_common.config import load_robot

R = load_robot("panda")
HOME = list(R.home)


def test_valid_trajectory_is_reordered_and_interpolated():
    names = list(reversed(R.joint_names))
    pts = [list(reversed(HOME)), list(reversed(list(R.home + 0.1)))]
    tr = validate_trajectory(names, [0.0, 2.0], pts, R, q_now=R.home)
    np.testing.assert_allclose(tr(1.0), R.home + 0.05)
    np.testing.assert_allclose(tr(5.0), R.home + 0.1)


@pytest.mark.parametrize("names, times, points, msg", [
    (R.joint_names[:6], [0.0], [HOME[:6]], "joint names"),
    (R.joint_names[:6] + ["elbow"], [0.0], [HOME], "unknown joint"),
    (R.joint_names, [0.0, 1.0], [HOME, HOME[:6]], "has 6 positions"),
    (R.joint_names, [0.0, 1.0], [HOME, [float("nan")] * 7], "NaN"),
    (R.joint_names, [0.0, 1.0, 1.0], [HOME, HOME, HOME], "strictly increasing"),
    (R.joint_names, [0.0, 1.0], [HOME, HOME[:3] + [0.5] + HOME[4:]], "outside"),
    (R.joint_names, [], [], "no points"),
    (R.joint_names, [0.0], [HOME, HOME], "1 times for 2 points"),
    # 2 rad in 10 ms, about 100 x the velocity limits: rejected, not executed at the step bound
    (R.joint_names, [0.0, 0.01], [HOME, HOME[:1] + [HOME[1] + 0.0] + HOME[2:3] + [HOME[3] + 2.0] + HOME[4:]],
     "above its velocity limit"),
    # a first point reached too fast from where the robot is
    (R.joint_names, [0.01], [HOME[:6] + [HOME[6] + 1.0]], "above its velocity limit"),
])
def test_bad_trajectories_rejected(names, times, points, msg):
    with pytest.raises(TrajectoryError, match=msg):
        validate_trajectory(names, times, points, R, q_now=R.home)


def test_trajectory_at_the_velocity_limit_is_accepted():
    b = R.home + 0.5
    T = float(np.max(0.5 / R.dq_max))
    tr = validate_trajectory(R.joint_names, [0.0, T], [HOME, list(b)], R, q_now=R.home)
    np.testing.assert_allclose(tr.goal, b)
