"""When a goal ends (goal_monitor, ROS-free): success, force limit, stuck at the limit, settle
timeout, QP failures, and a hold for missing inputs, on the trajectory's own clock."""
import numpy as np
import pytest

from contact_aware_control.control_qp import QPResult
from contact_aware_control.controller import TickOutput
from contact_aware_control.goal_monitor import GoalMonitor, MonitorConfig

GOAL = np.full(7, 0.5)
START = np.zeros(7)


def tick(q_ref=GOAL, forces=(), held=False, reason=""):
    res = QPResult(np.zeros(7), np.zeros(7), np.zeros(0), 1 if held else 0, reason, 0.0)
    return TickOutput(np.zeros(7), np.asarray(q_ref, float), res, held, reason, list(forces))


def monitor(**cfg):
    return GoalMonitor(GOAL, 2.0, 10.0, START, 100.0, MonitorConfig(**cfg))


def run(m, qs, outs, holds=None, dt=0.001, paused=None):
    """Steps the monitor; the trajectory clock stops on ticks in ``paused`` (as the core's)."""
    steps = 0  # of the trajectory clock
    for i, (q, out) in enumerate(zip(qs, outs)):
        r = m.step(100.0 + i * dt, steps * dt, q, out, (holds or {}).get(i, ""))
        if r is not None:
            return r, i
        if not (paused and i in paused):
            steps += 1
    return None, len(qs)


def test_success_at_the_end_of_the_trajectory_within_tolerance():
    m = monitor()
    n = 2500
    qs = [START + (GOAL - START) * min(1.0, i / 2000) for i in range(n)]
    r, i = run(m, qs, [tick()] * n)
    assert r.code == "SUCCESS" and i in (2000, 2001) and r.final_error < 0.01 and not r.limit_violated
    assert r.duration == pytest.approx(2.0, abs=2e-3)


def test_a_force_above_the_tolerance_is_no_success():
    m = monitor()
    qs = [GOAL] * 2100
    outs = [tick(forces=[11.5] if i == 50 else [1.0]) for i in range(2100)]
    r, _ = run(m, qs, outs)
    assert r.code == "FORCE_LIMIT_EXCEEDED" and r.limit_violated and r.max_contact_force == 11.5


def test_stuck_at_the_force_limit_without_progress():
    m = monitor(stuck_time=1.0)
    qs = [START + 0.1] * 3000   # blocked
    r, i = run(m, qs, [tick(forces=[9.5])] * 3000)
    assert r.code == "STUCK" and "no progress" in r.message and 1000 <= i <= 1002


def test_blocked_below_the_force_limit_is_not_stuck_until_the_settle_timeout():
    m = monitor(stuck_time=1.0, settle_timeout=1.0)
    qs = [START + 0.1] * 4000
    r, i = run(m, qs, [tick(forces=[5.0])] * 4000)
    assert r.code == "STUCK" and "after the trajectory end" in r.message and 3000 <= i <= 3002


def test_consecutive_qp_failures_end_the_goal():
    m = monitor(max_qp_failures=5)
    outs = [tick(held=(i % 7 < 4), reason="primal infeasible") for i in range(98)]  # runs of 4: fine
    outs += [tick(held=True, reason="primal infeasible")] * 5
    r, i = run(m, [START] * len(outs), outs)
    assert r.code == "QP_FAILED" and "5 consecutive ticks" in r.message and i == 102
    assert r.qp_failures > 5


def test_held_for_missing_inputs_ends_in_a_fault_that_says_why():
    """A hold for the inputs stops the trajectory clock: no stuck, no settle timeout, but after
    hold_timeout the goal ends with the reason."""
    m = monitor(hold_timeout=3.0, settle_timeout=1.0)
    n = 5000
    held = {i: "no contact information yet (nothing received on /contacts/estimated)" for i in range(n)}
    r, i = run(m, [START] * n, [tick(held=True, reason=held[0])] * n, holds=held, paused=set(range(n)))
    assert r.code == "FAULT" and "no contact information" in r.message and i == 3000
    assert r.qp_failures == 0  # holds for the inputs are not failures of the law


def test_a_hold_does_not_count_as_lack_of_progress():
    m = monitor(stuck_time=1.0, hold_timeout=10.0)
    n = 3000
    holds = {i: "stale contacts" for i in range(100, 2900)}
    qs = [START + 0.1] * n
    r, _ = run(m, qs, [tick(forces=[9.5])] * n, holds=holds, paused=set(holds))
    assert r is None  # 2.8 s held at the limit, 0.2 s of trajectory time without progress


def test_a_trajectory_clock_waiting_at_the_bound_still_ends_stuck():
    """The core's trajectory clock stands still at the force bound; the goal's clock does not,
    so a blocked goal ends STUCK after stuck_time of goal time (with the trajectory's time
    alone it would wait for ever)."""
    m = monitor(stuck_time=1.0)
    out = tick(forces=[9.6])
    r = None
    for i in range(3000):
        r = m.step(100.0 + i * 0.001, 0.3, START + 0.1, out, "", elapsed=i * 0.001)
        if r is not None:
            break
    assert r is not None and r.code == "STUCK" and "no progress" in r.message and 1000 <= i <= 1002


def test_a_clock_waiting_at_a_small_bound_ends_stuck():
    """A finger at its 2 N bound makes the core's clock wait (clock_rate 0) far below 0.9 f_max:
    without progress the goal still ends STUCK after stuck_time (a trial run waited 400 s)."""
    m = monitor(stuck_time=1.0)
    out = tick(forces=[2.4])
    out.clock_rate = 0.0
    r = None
    for i in range(3000):
        r = m.step(100.0 + i * 0.001, 0.1, START + 0.1, out, "", elapsed=i * 0.001)
        if r is not None:
            break
    assert r is not None and r.code == "STUCK" and 1000 <= i <= 1002


def test_a_reference_moving_freely_is_progress_so_a_moment_at_a_bound_is_not_stuck():
    """A path that leads around a band: 1.5 s with the reference advancing and no joint nearer
    its goal, then a finger's first touch stands the clock for 50 ms. That is not STUCK; a
    clock that then stands for stuck_time is."""
    m = monitor(stuck_time=1.0)
    free, touch = tick(), tick(forces=[0.4])
    touch.clock_rate = 0.0
    r = None
    for i in range(3000):
        if i < 1500:
            s, out = i * 0.001, free
        elif i < 1550:                       # the first touch: the clock stands
            s, out = 1.5, touch
        elif i < 1600:                       # released: it runs on
            s, out = 1.5 + (i - 1550) * 0.001, free
        else:                                # it stands for good
            s, out = 1.55, touch
        r = m.step(100.0 + i * 0.001, s, START + 0.1, out, "", elapsed=i * 0.001)
        if r is not None:
            break
    assert r is not None and r.code == "STUCK" and 2590 <= i <= 2602


def test_config_is_validated():
    with pytest.raises(ValueError, match="force_tolerance"):
        MonitorConfig(force_tolerance=0.5)
    with pytest.raises(ValueError, match="hold_timeout"):
        MonitorConfig(hold_timeout=float("nan"))
    with pytest.raises(ValueError, match="max_qp_failures"):
        MonitorConfig(max_qp_failures=0)


def test_joints_within_tolerance_but_the_end_effector_not_is_no_success():
    """A largest joint error within goal_tolerance with several joints erring the same way put
    the end effector 10.3 mm from the goal in a demo: the position check holds the goal open
    until the end effector is within position_tolerance, then ends it SUCCESS."""
    calls = []

    def ee_distance(q):  # 10.3 mm for the first 500 checks, then 4 mm
        calls.append(q)
        return 0.0103 if len(calls) <= 500 else 0.004
    m = GoalMonitor(GOAL, 2.0, 10.0, START, 100.0, MonitorConfig(position_tolerance=0.005),
                    ee_distance=ee_distance)
    r, i = run(m, [GOAL + 0.0099] * 3000, [tick()] * 3000)
    assert r.code == "SUCCESS" and r.position_error == pytest.approx(0.004) and "4.0 mm" in r.message
    assert i == 2500 and len(calls) == 501  # checked only from the trajectory's end (tick 2000)


def test_the_end_effector_never_within_tolerance_ends_at_the_settle_timeout_saying_so():
    m = GoalMonitor(GOAL, 2.0, 10.0, START, 100.0, MonitorConfig(settle_timeout=1.0),
                    ee_distance=lambda q: 0.008)
    r, i = run(m, [GOAL] * 4000, [tick()] * 4000)
    assert r.code == "STUCK" and "end effector 8.0 mm" in r.message and 3000 <= i <= 3002


def test_ee_distance_to_is_the_forward_kinematics_distance():
    from contact_aware_common.config import load_robot
    from contact_aware_common.robot_model import RobotModel
    from contact_aware_control.goal_monitor import ee_distance_to
    robot = load_robot("panda")
    model = RobotModel(robot)
    q_goal = np.array(robot.home, float)
    model.update(q_goal + 0.2)  # the tick's kinematics elsewhere: left as they are
    before = model.frame_pose(model.ee_frame_id).translation.copy()
    d = ee_distance_to(model, q_goal)
    assert d(q_goal) == pytest.approx(0.0, abs=1e-12)
    q = q_goal.copy()
    q[0] += 0.01  # about the base's vertical axis: the distance is the arc's chord
    r = np.hypot(*model.ee_position(q_goal)[:2])
    assert d(q) == pytest.approx(2 * r * np.sin(0.005), rel=1e-6)
    assert np.array_equal(model.frame_pose(model.ee_frame_id).translation, before)
