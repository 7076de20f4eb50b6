"""The controller core's work per tick stays bounded whatever the contact estimates say (ROS-free;
issue "the 1 kHz loop never stalls"): counted in solver iterations, not in time."""
import math

import numpy as np
import pytest

from contact_aware_common.config import load_robot
from contact_aware_control.contact_input import ContactLimits, admit
from contact_aware_control.controller import ContactInput, ControllerCore
from contact_aware_control.trajectory import JointTrajectory

ROBOT = load_robot("panda")


def tracking_core():
    c = ControllerCore(ROBOT, law="qp", f_max=10.0)
    c.start(JointTrajectory([0.0, 60.0], [ROBOT.home, ROBOT.home + np.array([0.4, 0, 0, 0.2, 0, 0, 0])]), 0.0)
    return c


def drive(c, contacts_of_tick, ticks):
    """Ticks with the contacts of ``contacts_of_tick(k)`` through the node's admission; the arm
    follows its command with a lag. Returns the tick outputs."""
    q, outs = ROBOT.home.copy(), []
    for k in range(ticks):
        adm = admit(contacts_of_tick(k), set(ROBOT.link_names), ContactLimits())
        outs.append(c.tick(k * 1e-3, q, adm.contacts))
        q = 0.9 * q + 0.1 * outs[-1].q_cmd
    return outs


def test_a_phantom_contact_far_above_the_bound_keeps_every_tick_cheap():
    """A contact force of 1e9 N (clamped to 200 N) that never answers the arm's motion: the
    learned model bias once wound up to 216 N, the contact's bound went to -206 N, and every
    tick ran the solver to its iteration limit (1000-2000 iterations, 20-1000 ms). The bound
    now stays at or above zero; the QP releases the contact in a few iterations a tick."""
    phantom = lambda k: [ContactInput("panda_link5", np.array([0.3, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]),
                                      1e9, math.inf, "cabinet/left_wall")]
    outs = drive(tracking_core(), phantom, 1500)
    iters = np.array([o.result.iterations for o in outs])
    assert np.all([np.isfinite(o.q_cmd).all() for o in outs])
    assert np.percentile(iters, 99) <= 20 and iters.max() <= 300, np.sort(iters)[-10:]
    assert all(o.clock_rate == -1.0 for o in outs[1:])  # far above the bound: the reference retreats
    assert not any(o.result.infeasible for o in outs)


def test_two_hundred_contradicting_contacts_cost_a_bounded_number_of_iterations():
    """200 random contacts (merged per link to 10) whose model contradicts itself: the first
    solve is cut at its budget (20 / 10) and the retry at its own (50 / 20)."""
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(200, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    many = [ContactInput(ROBOT.link_names[i % len(ROBOT.link_names)], rng.uniform(-0.5, 0.5, 3) + [0.3, 0, 0.5],
                         normals[i], rng.uniform(0, 5), math.inf, f"thing{i}") for i in range(200)]
    outs = drive(tracking_core(), lambda k: [ContactInput(c.link, c.position, c.normal, c.force, c.stiffness,
                                                          c.object) for c in many], 300)
    iters = np.array([o.result.iterations for o in outs])
    assert iters.max() <= 20 * 11 + 50 * 21, iters.max()
    assert np.median(iters) <= 200, np.median(iters)
    # the contradiction shows as soft rows in use (the controller node counts such ticks); the
    # problem is always feasible, so no solve ends PRIMAL_INFEASIBLE
    relaxed = [o.result.relaxed for o in outs]
    assert any(relaxed) and all(o.result.status == 0 for o in outs if o.result.relaxed), sum(relaxed)
    assert not any(o.result.infeasible for o in outs)
    assert np.all([np.isfinite(o.q_cmd).all() for o in outs])
    assert np.all(np.abs(np.diff([o.q_cmd for o in outs], axis=0)) <= ROBOT.dq_max * 1e-3 + 1e-12)


def test_a_qp_that_runs_out_of_iterations_holds_at_the_measured_state():
    """The hold fallback: with one iteration allowed per solve, a tick with a contact cannot be
    solved; the command is then the measured state (within the step bound of the last
    command), not the last command, which can lie ahead of the arm in a contact."""
    c = tracking_core()
    q = ROBOT.home.copy()
    for k in range(200):  # free space: the command runs ahead of the arm with the feedforward
        c.tick(k * 1e-3, q, [])
    ahead = c.q_cmd.copy()
    assert np.abs(ahead - q).max() > 1e-3
    c.law.qp.budget = {False: (1, 1), True: (1, 1)}
    wall = [ContactInput("panda_link7", np.array([0.4, 0.1, 0.5]), np.array([0.0, 1.0, 0.0]), 5.0, math.inf,
                         "cabinet/left_wall")]
    out = c.tick(0.2, q, wall)
    assert out.held and "QP not solved" in out.reason and out.result.iterations >= 1
    step = ROBOT.dq_max * 1e-3
    np.testing.assert_allclose(out.q_cmd, np.clip(q, ahead - step, ahead + step), atol=1e-12)
    assert np.all(np.abs(out.q_cmd - q) <= np.abs(ahead - q) + 1e-12)  # towards the arm


def test_the_trajectory_clock_stands_while_the_law_fails_and_runs_on_when_it_solves():
    """A failed QP tick holds the arm, so the reference waits for it: the trajectory's time
    stands over 30 failed ticks while the goal's clock runs on, and advances again, one tick at
    a time, once the QP solves."""
    c = tracking_core()
    q = ROBOT.home.copy()
    for k in range(100):
        c.tick(k * 1e-3, q, [])
    s0, g0 = c.trajectory_time(), c.goal_time()
    wall = [ContactInput("panda_link7", np.array([0.4, 0.1, 0.5]), np.array([0.0, 1.0, 0.0]), 5.0, math.inf,
                         "cabinet/left_wall")]
    budget = c.law.qp.budget
    c.law.qp.budget = {False: (1, 1), True: (1, 1)}
    for k in range(100, 130):
        out = c.tick(k * 1e-3, q, wall)
        assert out.held and "QP not solved" in out.reason
    assert c.trajectory_time() == s0
    assert c.goal_time() == pytest.approx(g0 + 0.030, abs=1e-9)
    c.law.qp.budget = budget
    for k in range(130, 140):
        out = c.tick(k * 1e-3, q, [])
        assert not out.held
    assert c.trajectory_time() == pytest.approx(s0 + 0.010, abs=1e-9)


def test_a_contact_on_an_unknown_link_holds_and_the_trajectory_clock_stands():
    """A contact the robot model cannot place (a link it does not have) is a tick the law cannot
    take: the core holds, saying why, and the reference waits as on a failed QP."""
    c = tracking_core()
    q = ROBOT.home.copy()
    for k in range(50):
        c.tick(k * 1e-3, q, [])
    s0 = c.trajectory_time()
    ghost = [ContactInput("panda_link99", np.array([0.4, 0.1, 0.5]), np.array([0.0, 1.0, 0.0]), 5.0, math.inf,
                          "cabinet/left_wall")]
    for k in range(50, 60):
        out = c.tick(k * 1e-3, q, ghost)
        assert out.held and "panda_link99" in out.reason
        assert np.all(np.isfinite(out.q_cmd))
    assert c.trajectory_time() == s0
