"""The arm's kinematics: the batched reduced Jacobians are n^T of the point Jacobians, and a point's
Jacobian gives its velocity."""
import numpy as np
import pinocchio as pin
import pytest

from contact_aware_common.config import load_robot
from contact_aware_common.robot_model import RobotModel

ROBOT = load_robot("panda")


def test_the_batched_reduced_jacobians_are_the_single_ones_and_give_the_normal_speed():
    m = RobotModel(ROBOT)
    rng = np.random.default_rng(3)
    links = ["panda_link2", "panda_link4", "panda_link4", "panda_link7", "panda_hand", "panda_leftfinger"]
    for _ in range(20):
        q = rng.uniform(ROBOT.q_min, ROBOT.q_max)
        m.update(q)
        P = rng.normal(scale=0.3, size=(len(links), 3)) + [0.3, 0.0, 0.5]
        N = rng.normal(size=(len(links), 3))
        N /= np.linalg.norm(N, axis=1, keepdims=True)
        rows = m.reduced_jacobians(links, list(P), list(N))
        single = np.array([n @ m.point_jacobian(link, p) for link, p, n in zip(links, P, N)])
        np.testing.assert_allclose(rows, single, rtol=0, atol=1e-12)
        # the row's meaning: the speed along n of the point moving with its link
        dq = rng.normal(size=ROBOT.n) * 1e-7
        moved = m.model.createData()
        pin.framesForwardKinematics(m.model, moved, q + dq)
        for link, p, n, row in zip(links, P, N, rows):
            fid = m.frame_id(link)
            p_new = moved.oMf[fid].act(m.frame_pose(fid).actInv(p))
            assert abs(n @ (p_new - p) - row @ dq) < 1e-3 * np.abs(row @ dq) + 1e-13
    assert m.reduced_jacobians([], [], []).shape == (0, ROBOT.n)


def test_a_point_that_is_not_a_3_vector_or_an_unknown_link_raises():
    m = RobotModel(ROBOT)
    m.update(ROBOT.home)
    with pytest.raises(ValueError):
        m.reduced_jacobians(["panda_hand"], [np.zeros(2)], [np.array([0.0, 0.0, 1.0])])
    with pytest.raises(ValueError):
        m.reduced_jacobians(["no_such_link"], [np.zeros(3)], [np.array([0.0, 0.0, 1.0])])
