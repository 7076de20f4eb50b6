"""The impact bound's rows (impact_bound.ImpactBound) and the QP's use of them: the approach
speed of the robot's surface near the nominal cabinet, at the measured state."""
import numpy as np
import pytest

from contact_aware_common.config import load_robot, load_scene
from contact_aware_common.robot_model import RobotModel
from contact_aware_control.control_qp import ContactAwareQP
from contact_aware_control.impact_bound import NO_ROW, ImpactBound

ROBOT = load_robot("panda")
SCENE = load_scene("stowing")
F = 14.25


def _bound(**kw):
    m = RobotModel(ROBOT)
    return ImpactBound(ROBOT, SCENE, m, **kw), m


def _hand_above_floor():
    """A configuration with the hand inside the bay, a few cm above its floor (from the demo
    scene's goal region: the planner's goal IK is not needed, a scan of joint 2/4 finds one)."""
    ib, m = _bound()
    for a in np.linspace(0.2, 1.0, 17):
        for b in np.linspace(-2.6, -1.2, 15):
            q = ROBOT.home.copy()
            q[1], q[3] = a, b
            m.update(q)
            ib.rows(F)
            floor = [d for l, bx, d in ib.last if bx == "bay_floor" and l == "panda_hand"]
            if floor and 0.01 < min(floor) < 0.03:
                return q, ib, m
    pytest.skip("no configuration with the hand just above the bay floor in the scan")


def test_no_rows_far_from_the_cabinet():
    ib, m = _bound()
    m.update(ROBOT.home)
    G, h = ib.rows(F)
    far = [d for _, _, d in ib.last]
    assert all(d < ib.zone for d in far)
    # unused rows are inert
    unused = h >= NO_ROW
    assert np.all(G[unused] == 0.0)


def test_rows_bound_the_approach_speed_of_the_nearest_point_by_distance():
    q, ib, m = _hand_above_floor()
    G, h = ib.rows(F)
    used = h < NO_ROW
    assert used.any()
    v0 = F / ib.Z
    # every bound is v0 + d / T_brake shared over the axes, never above that
    for (l, bx, d), hi in zip(ib.last, h[used]):
        assert hi <= v0 + d / ib.brake_time + 1e-12
        assert hi >= (v0 + d / ib.brake_time) / np.sqrt(3) - 1e-12
    # a joint velocity moving the hand straight down: its rows read the hand's approach speed
    m.update(q)
    J = m.point_jacobian("panda_hand", m.frame_pose("panda_hand").translation)
    dq = np.linalg.pinv(J) @ np.array([0.0, 0.0, -0.1])
    lag = ROBOT.damping / ROBOT.stiffness
    rows = [i for i, (l, bx, _) in enumerate(ib.last) if l == "panda_hand" and bx == "bay_floor"]
    speeds = G[rows] @ (lag * dq)
    assert speeds.max() > 0.05  # the floor rows see the hand coming down at 0.1 m/s


def test_the_qp_keeps_the_predicted_approach_under_the_rows():
    q, ib, m = _hand_above_floor()
    G, h = ib.rows(F)
    qp = ContactAwareQP(ROBOT.stiffness, ROBOT.q_min, ROBOT.q_max, ROBOT.dq_max / 1000)
    # a reference that pulls the hand down hard (into the floor), from a command at the arm
    J = m.point_jacobian("panda_hand", m.frame_pose("panda_hand").translation)
    q_ref = q + np.linalg.pinv(J) @ np.array([0.0, 0.0, -0.05])
    free = qp.solve(q, q, q_ref, [], F)
    bounded = qp.solve(q, q, q_ref, [], F, impact=(G, h, ib.Z))
    assert free.status == 0 and bounded.status == 0
    used = h < NO_ROW
    a_free, a_b = free.q_pred - q, bounded.q_pred - q
    assert (G[used] @ a_free > h[used] + 1e-3).any()      # without the rows the hand would go faster
    assert np.all(G[used] @ a_b <= h[used] + 1e-6)        # with them, within the bound
    assert np.linalg.norm(bounded.q_cmd - q_ref) > np.linalg.norm(free.q_cmd - q_ref)


def test_the_retry_without_the_impact_rows_is_taken_only_where_it_keeps_them():
    """The first solve cut at one iteration, so every tick goes to the retry, which has no
    impact rows: a reference that pulls the hand down onto the bay floor gets a hold (the
    retry's command would pass the rows, as the unbounded solve shows), and the same reference
    lifting the hand gets the retry's command."""
    q, ib, m = _hand_above_floor()
    G, h = ib.rows(F)
    J = m.point_jacobian("panda_hand", m.frame_pose("panda_hand").translation)
    down = np.linalg.pinv(J) @ np.array([0.0, 0.0, -0.05])
    qp = ContactAwareQP(ROBOT.stiffness, ROBOT.q_min, ROBOT.q_max, ROBOT.dq_max / 1000)
    qp.budget = {False: (1, 1), True: (50, 20)}
    into, away = qp.solve(q, q, q + down, [], F, impact=(G, h, ib.Z)), qp.solve(q, q, q - down, [], F, impact=(G, h, ib.Z))
    free = ContactAwareQP(ROBOT.stiffness, ROBOT.q_min, ROBOT.q_max, ROBOT.dq_max / 1000).solve(q, q, q + down, [], F)
    assert into.retried and into.status == 1 and "impact bound" in into.message
    assert np.array_equal(into.q_cmd, q)                     # the last command: the arm holds
    assert away.retried and away.status == 0 and np.linalg.norm(away.q_cmd - q) > 1e-4
    assert free.status == 0 and np.linalg.norm(free.q_cmd - q) > 1e-4
    used = h < NO_ROW
    assert (G[used] @ (free.q_pred - q) > h[used] + 1e-3).any()  # what the hold kept out


def test_bad_options_are_refused():
    m = RobotModel(ROBOT)
    for kw in ({"impact_distance": (-0.01, 0, 0)}, {"impact_impedance": 0.0}, {"brake_time": float("nan")},
               {"zone": -1.0}, {"max_rows": 0}):
        with pytest.raises(ValueError):
            ImpactBound(ROBOT, SCENE, m, **kw)


def test_the_trajectory_clock_slows_where_the_reference_would_break_the_rows():
    """ControllerCore._impact_rate: a reference moving the hand down onto the bay floor fast is
    slowed (the clock's rate below 1, to what keeps the rows); the same motion away from the
    floor, and the same motion without the bound, run at rate 1."""
    from contact_aware_control.controller import ControllerCore
    from contact_aware_control.trajectory import JointTrajectory

    q, ib, m = _hand_above_floor()
    J = m.point_jacobian("panda_hand", m.frame_pose("panda_hand").translation)
    down = np.linalg.pinv(J) @ np.array([0.0, 0.0, -0.05])  # 5 cm down over 0.1 s: 0.5 m/s
    rates = {}
    for name, goal, bound in (("down", q + down, True), ("up", q - down, True), ("unbounded", q + down, False)):
        core = ControllerCore(ROBOT, law="qp", f_max=15.0, impact_bound={"scene": SCENE} if bound else None)
        core.tick(0.0, q, [])
        core.start(JointTrajectory([0.0, 0.1], [q, goal]), 0.0)
        out = core.tick(0.001, q, [])
        assert not out.held and np.all(np.isfinite(out.q_cmd))
        rates[name] = out.clock_rate
    assert 0.0 < rates["down"] < 0.5, rates
    assert rates["up"] == 1.0 and rates["unbounded"] == 1.0, rates


def test_each_row_is_the_approach_speed_of_its_point_along_its_normal():
    """Each row (assembled for all rows at once) is n^T J(q, p) Dq^-1 Kq of its robot point p
    (RobotModel.point_jacobian), n is a cabinet axis pointing from p towards its nominal box,
    and its bound is v0 + d / T_brake, d being p's distance to the grown box, shared over the
    axes p is outside the nominal box on."""
    q, ib, m = _hand_above_floor()
    G, h = ib.rows(F)
    used = np.nonzero(h < NO_ROW)[0]
    assert used.size >= 2 and len(ib.last) == used.size == len(ib.last_points)
    m.update(q)
    v0 = F / ib.Z
    first = None  # the first row of each pair is made for p, the point nearest to the nominal box
    for r in used:
        link, box, d = ib.last[r]
        p, n = ib.last_points[r], ib.last_normals[r]
        np.testing.assert_allclose(G[r], ib.inv_lag * (n @ m.point_jacobian(link, p)), rtol=1e-9, atol=1e-12)
        if first is None or ib.last[first] != ib.last[r]:
            first = r
        j = ib.box_names.index(box)
        pc = (ib.last_points[first] - ib.t) @ ib.R                         # cabinet frame
        to_box = np.clip(pc, ib.lo[j], ib.hi[j]) - pc
        ax = int(np.argmax(np.abs(n @ ib.R)))
        assert np.isclose(abs(n @ ib.R[:, ax]), 1.0)                       # a cabinet axis
        assert to_box[ax] * (n @ ib.R[:, ax]) > 0.0                        # towards the box
        assert np.isclose(d, np.linalg.norm(np.clip(pc, ib.glo[j], ib.ghi[j]) - pc), atol=1e-6)
        outside = np.abs(to_box) > 1e-6
        assert np.isclose(h[r], (v0 + d / ib.brake_time) / np.sqrt(outside.sum()), rtol=1e-6)
